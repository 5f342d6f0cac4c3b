"""Distance quality: Spearman correlation of a model's minimal-path distance with the true geodesic
step distance on the maze, over all pairs and cross-room pairs, beside plain Euclidean distance.

Writes ``results/distance_quality.{json,md}``. Run:
``python benchmarks/distance_quality.py --model runs/demo/model.zip --seed 0``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

import sc_envs
from sb3_sc import SCTD3, GoalTD3, OfflineDataset
from sb3_sc.common.io import write_json, write_text

RESULTS = Path(__file__).resolve().parents[1] / "results"


def room(xy: np.ndarray) -> np.ndarray:
    return (xy[:, 0] > 0).astype(int) + 2 * (xy[:, 1] < 0).astype(int)


def distance_quality(model, dataset: OfflineDataset, n_pairs: int = 4000, seed: int = 0) -> dict[str, float]:
    """Spearman rho of model.distance and of Euclidean distance against geodesic distance."""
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
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, nargs="+", required=True, help="SCTD3 or GoalTD3 zip files")
    parser.add_argument("--dataset", type=Path, default=None, help="default: the model's own dataset")
    parser.add_argument("--pairs", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="distance_quality")
    args = parser.parse_args()
    rows = {}
    for path in args.model:
        cls = GoalTD3 if "goal" in path.name.lower() else SCTD3
        data = OfflineDataset.load(args.dataset) if args.dataset else None
        model = cls.load(path, dataset=data)
        rows[str(path)] = distance_quality(model, model.dataset, args.pairs, args.seed)
        print(path, rows[str(path)])
    write_json(RESULTS / f"{args.out}.json", {"command": "python benchmarks/distance_quality.py " +
                                              " ".join(f"--model {m}" for m in args.model), "results": rows})
    lines = ["# Distance quality (Spearman rho with the geodesic distance)", "",
             "| model | all pairs | cross-room | Euclidean all | Euclidean cross-room |", "|---|---:|---:|---:|---:|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['model_all']:.3f} | {r['model_cross_room']:.3f} | {r['euclidean_all']:.3f} | "
                     f"{r['euclidean_cross_room']:.3f} |")
    write_text(RESULTS / f"{args.out}.md", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
