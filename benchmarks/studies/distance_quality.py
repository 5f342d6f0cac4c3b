"""Distance quality: Spearman correlation with the true geodesic distance on a maze (URLB's four
rooms, or a PointMaze), over all pairs and over cross-room pairs, of a model's minimal-path distance
(``model.distance``, the goal reacher's Eq. 5), of its latent distance ||varphi(s) - varphi(g)|| (what
the clusters are made of; SCTD3 only) and of plain Euclidean distance. Cross-room pairs: in different
rooms of the four-room maze; on a PointMaze, pairs whose straight segment crosses a wall.

Writes ``results/distance_quality/<out>.{json,md,png}`` (``--out``, default ``distance_quality``; the png: model
distance against geodesic distance). Run:
``python benchmarks/studies/distance_quality.py --model runs/demo/model.zip --seed 0``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

import sc_envs
from sb3_sc import SCTD3, GoalTD3, OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.viz.figures import pyplot, save_png

RESULTS = Path(__file__).resolve().parents[2] / "results" / "distance_quality"


def room(xy: np.ndarray) -> np.ndarray:
    return (xy[:, 0] > 0).astype(int) + 2 * (xy[:, 1] < 0).astype(int)


def cross_room(domain: str, s: np.ndarray, g: np.ndarray, n_points: int = 64) -> np.ndarray:
    """(N,) bool: the pairs of xy (N, 2) in different rooms (four-room maze), or whose straight segment
    crosses a wall (PointMaze, tested at ``n_points`` points along it)."""
    if domain == "point_mass_maze":
        return room(s) != room(g)
    geometry = sc_envs.geometry(domain)
    along = np.linspace(0.0, 1.0, n_points)[:, None, None]
    points = (1 - along) * s[None] + along * g[None]  # (n_points, N, 2)
    return ~geometry.is_free(points.reshape(-1, 2)).reshape(n_points, -1).all(0)


@dataclass(frozen=True)
class Pairs:
    """Random pairs of dataset states (both free), their geodesic distance and whether they are cross-room."""

    s: np.ndarray
    g: np.ndarray
    geodesic: np.ndarray
    cross_room: np.ndarray


def sample_pairs(dataset: OfflineDataset, n_pairs: int = 4000, seed: int = 0) -> Pairs:
    """``n_pairs`` random pairs of the dataset's s' (those with both ends in the free space kept)."""
    rng = np.random.default_rng(seed)
    geometry = sc_envs.geometry(dataset.domain)
    i, j = rng.integers(len(dataset), size=(2, n_pairs))
    s, g = dataset.next_observations[i], dataset.next_observations[j]
    keep = geometry.is_free(s[:, :2]) & geometry.is_free(g[:, :2])
    s, g = s[keep], g[keep]
    return Pairs(s, g, geometry.geodesic(s[:, :2], g[:, :2]), cross_room(dataset.domain, s[:, :2], g[:, :2]))


def distance_quality(model, dataset: OfflineDataset, n_pairs: int = 4000, seed: int = 0,
                     pairs: Pairs | None = None) -> dict[str, Any]:
    """Spearman rho of model.distance, of the latent distance (models with a ``latent``) and of Euclidean
    distance against geodesic distance; ``curve``: the mean and sd of model.distance per decile of the
    geodesic distance.

    :param pairs: the pairs to measure on (default: ``sample_pairs(dataset, n_pairs, seed)``)
    """
    p = pairs if pairs is not None else sample_pairs(dataset, n_pairs, seed)
    s, g, true, cross = p.s, p.g, p.geodesic, p.cross_room
    predicted = model.distance(s, g)
    measures = {"model": predicted, "euclidean": np.linalg.norm(s[:, :2] - g[:, :2], axis=1)}
    if hasattr(model, "latent"):
        measures["latent"] = np.linalg.norm(model.latent(s) - model.latent(g), axis=1)
    out: dict[str, Any] = {"domain": dataset.domain, "pairs": len(s), "cross_room_pairs": int(cross.sum())}
    for name, mask in (("all", np.ones(len(s), bool)), ("cross_room", cross)):
        for measure, values in measures.items():
            out[f"{measure}_{name}"] = float(spearmanr(values[mask], true[mask]).statistic)
    edges = np.quantile(true, np.linspace(0, 1, 11))
    bins = np.clip(np.searchsorted(edges, true, side="right") - 1, 0, 9)
    out["curve"] = {"geodesic": [float(true[bins == b].mean()) for b in range(10)],
                    "mean": [float(predicted[bins == b].mean()) for b in range(10)],
                    "sd": [float(predicted[bins == b].std()) for b in range(10)]}
    return out


def plot_curves(rows: dict[str, dict], path: Path) -> Path:
    """Mean (+- sd) minpath distance in steps against the geodesic distance, one line per model."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for name, row in rows.items():
        c = row["curve"]
        mean, sd = np.array(c["mean"]), np.array(c["sd"])
        ax.plot(c["geodesic"], mean, marker="o", ms=3, label=Path(name).parent.name + "/" + Path(name).stem)
        ax.fill_between(c["geodesic"], mean - sd, mean + sd, alpha=0.15)
    ax.set_xlabel("geodesic distance (maze units)")
    ax.set_ylabel("model.distance (steps)")
    ax.set_title("minpath distance vs true shortest path (deciles)", fontsize=10)
    ax.legend(fontsize=7)
    return save_png(fig, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, nargs="+", required=True,
                        help='SCTD3 or GoalTD3 zip files (GoalTD3 when "goal" is in the path)')
    parser.add_argument("--dataset", type=Path, default=None, help="default: the model's own dataset")
    parser.add_argument("--pairs", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="distance_quality", help="results/distance_quality/<out>.{json,md,png}")
    args = parser.parse_args()
    rows = {}
    for path in args.model:
        cls = GoalTD3 if "goal" in str(path).lower() else SCTD3
        data = OfflineDataset.load(args.dataset) if args.dataset else None
        model = cls.load(path, dataset=data)
        rows[str(path)] = distance_quality(model, model.dataset, args.pairs, args.seed)
        print(path, {k: v for k, v in rows[str(path)].items() if k != "curve"})
    write_json(RESULTS / f"{args.out}.json", {"command": "python benchmarks/studies/distance_quality.py " +
                                              " ".join(f"--model {m}" for m in args.model), "results": rows})
    lines = ["# Distance quality (Spearman rho with the geodesic distance)", "",
             "model.distance: the goal reacher's Eq. (5); latent: ||varphi(s) - varphi(g)|| (SCTD3 only).", "",
             "| model | domain | model all | model cross-room | latent all | latent cross-room | Euclidean all | "
             "Euclidean cross-room |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    for name, r in rows.items():
        cells = [f"{r[k]:.3f}" if k in r else "—" for k in ("model_all", "model_cross_room", "latent_all",
                                                             "latent_cross_room", "euclidean_all",
                                                             "euclidean_cross_room")]
        lines.append(f"| {name} | {r['domain']} | " + " | ".join(cells) + " |")
    lines += ["", f"![distance against geodesic]({args.out}.png)"]
    write_text(RESULTS / f"{args.out}.md", "\n".join(lines) + "\n")
    plot_curves(rows, RESULTS / f"{args.out}.png")


if __name__ == "__main__":
    main()
