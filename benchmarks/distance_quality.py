"""Distance quality: Spearman correlation of a model's minimal-path distance with the true geodesic
step distance on the maze, over all pairs and cross-room pairs, beside plain Euclidean distance.

Writes ``results/distance_quality.{json,md,png}`` (the png: model distance against geodesic distance). Run:
``python benchmarks/distance_quality.py --model runs/demo/model.zip --seed 0``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

import sc_envs
from sb3_sc import SCTD3, GoalTD3, OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.viz.figures import pyplot, save_png

RESULTS = Path(__file__).resolve().parents[1] / "results"


def room(xy: np.ndarray) -> np.ndarray:
    return (xy[:, 0] > 0).astype(int) + 2 * (xy[:, 1] < 0).astype(int)


def distance_quality(model, dataset: OfflineDataset, n_pairs: int = 4000, seed: int = 0) -> dict[str, Any]:
    """Spearman rho of model.distance and of Euclidean distance against geodesic distance; ``curve``: the
    mean and sd of model.distance per decile of the geodesic distance."""
    rng = np.random.default_rng(seed)
    geometry = sc_envs.geometry(dataset.domain)
    i, j = rng.integers(len(dataset), size=(2, n_pairs))
    s, g = dataset.next_observations[i], dataset.next_observations[j]
    keep = geometry.is_free(s[:, :2]) & geometry.is_free(g[:, :2])
    s, g = s[keep], g[keep]
    true = geometry.geodesic(s[:, :2], g[:, :2])
    predicted = model.distance(s, g)
    euclid = np.linalg.norm(s[:, :2] - g[:, :2], axis=1)
    cross = room(s[:, :2]) != room(g[:, :2])
    out = {"pairs": len(s), "cross_room_pairs": int(cross.sum())}
    for name, mask in (("all", np.ones(len(s), bool)), ("cross_room", cross)):
        out[f"model_{name}"] = float(spearmanr(predicted[mask], true[mask]).statistic)
        out[f"euclidean_{name}"] = float(spearmanr(euclid[mask], true[mask]).statistic)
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
    parser.add_argument("--out", default="distance_quality")
    args = parser.parse_args()
    rows = {}
    for path in args.model:
        cls = GoalTD3 if "goal" in str(path).lower() else SCTD3
        data = OfflineDataset.load(args.dataset) if args.dataset else None
        model = cls.load(path, dataset=data)
        rows[str(path)] = distance_quality(model, model.dataset, args.pairs, args.seed)
        print(path, {k: v for k, v in rows[str(path)].items() if k != "curve"})
    write_json(RESULTS / f"{args.out}.json", {"command": "python benchmarks/distance_quality.py " +
                                              " ".join(f"--model {m}" for m in args.model), "results": rows})
    lines = ["# Distance quality (Spearman rho with the geodesic distance)", "",
             "| model | all pairs | cross-room | Euclidean all | Euclidean cross-room |", "|---|---:|---:|---:|---:|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['model_all']:.3f} | {r['model_cross_room']:.3f} | {r['euclidean_all']:.3f} | "
                     f"{r['euclidean_cross_room']:.3f} |")
    lines += ["", f"![distance against geodesic]({args.out}.png)"]
    write_text(RESULTS / f"{args.out}.md", "\n".join(lines) + "\n")
    plot_curves(rows, RESULTS / f"{args.out}.png")


if __name__ == "__main__":
    main()
