"""What the planning agent's auto mode measures on each task: the share of clusters that a task values most.

``sb3_sc.planning.task_mode`` plans for a task whose best clusters (w within half of its range of the
maximum) are at most 10% of all, and acts with the plain SC policy otherwise. This script shows that
share for every task of the given trained models (w inferred from 10,000 relabelled dataset
transitions, as zero-shot evaluation does), beside the mode the rule picks, so the threshold can be
checked against where planning was measured to help (the maze: results/grid_maze_planning/grid_maze_planning.md)
and to hurt (walker: results/dmc_planning/walker.md).

Run: ``python benchmarks/studies/planning_mode_rule.py --model runs/maze/model.zip --dataset data/maze
--model runs/walker/model.zip --dataset data/walker`` (seconds per model). Writes
``results/planning_mode_rule/planning_mode_rule.{json,md}``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import sc_envs
from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.io import write_json, write_text
from sb3_sc.planning import task_mode

RESULTS = Path(__file__).resolve().parents[2] / "results" / "planning_mode_rule"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", type=Path, action="append", required=True, help="a trained SCTD3 (repeat)")
    parser.add_argument("--dataset", type=Path, action="append", required=True, help="its dataset (one per --model)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the choice of reward samples")
    parser.add_argument("--out", default="planning_mode_rule")
    args = parser.parse_args()
    if len(args.model) != len(args.dataset):
        parser.error("give one --dataset per --model")
    rows = []
    for model_path, data_path in zip(args.model, args.dataset):
        data = OfflineDataset.load(data_path)
        model = SCTD3.load(model_path, dataset=data, device="cpu")
        for task in sc_envs.tasks(data.domain):
            w = np.asarray(model.infer_task(*reward_samples(data, task, 10_000, args.seed)))
            best = int((w >= w.max() - 0.5 * (w.max() - w.min())).sum())
            rows.append({"domain": data.domain, "task": task, "best_clusters": best, "clusters": len(w),
                         "share": best / len(w), "mode": task_mode(w)})
    pairs = " ".join(f"--model {m} --dataset {d}" for m, d in zip(args.model, args.dataset))
    command = f"python benchmarks/studies/planning_mode_rule.py {pairs}"
    write_json(RESULTS / f"{args.out}.json", {"command": command, "rows": rows})
    lines = [f"# {__doc__.splitlines()[0]}", "", f"`{command}`", "",
             "Best clusters: those whose w is within half of w's range of its maximum. The rule plans where they "
             "are at most 10% of all.", "",
             "| domain | task | best clusters | share | mode |", "|---|---|---:|---:|---|"]
    lines += [f"| {r['domain']} | {r['task']} | {r['best_clusters']} of {r['clusters']} | {100 * r['share']:.0f}% | "
              f"{r['mode']} |" for r in rows]
    write_text(RESULTS / f"{args.out}.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
