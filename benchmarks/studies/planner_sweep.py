"""Choose the planning agent's settings on one trained maze model: cells x lookahead x min_count.

For each setting: success over the 20 evaluation goals (and a few goals drawn in the free space)
in ``"plan"`` mode, the task inferred from reward samples. The chosen setting is then measured on
other seeds and goals by ``zero_shot_maze.py``. Resumable: finished settings are kept in the json.

Run: ``python benchmarks/studies/planner_sweep.py --model runs/zero_shot_maze/sc_seed0/model.zip --seed 0``
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
from maze_planning import free_goals, named_tasks, success_on_free_goals

from sb3_sc import SCTD3, HierarchicalSC, OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import describe_machine, machine_line
from sb3_sc.experiments.provenance import git_revision, revision_label

RESULTS = Path(__file__).resolve().parents[2] / "results" / "planner_sweep" / "planner_sweep"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, required=True)
    parser.add_argument("--dataset", type=Path, default=None, help="default: the model's own")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cells", type=int, nargs="+", default=[300, 1000, 3000])
    parser.add_argument("--lookahead", type=int, nargs="+", default=[1, 2, 3, 5])
    parser.add_argument("--min-count", type=int, nargs="+", default=[2])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--free-goals", type=int, default=10)
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args()
    data = OfflineDataset.load(args.dataset) if args.dataset else None
    model = SCTD3.load(args.model, dataset=data)
    json_path = args.results.with_suffix(".json")
    done = json.loads(json_path.read_text())["rows"] if json_path.exists() else {}
    revision, machine = git_revision(), describe_machine()
    goals_xy = free_goals(args.free_goals, args.seed)
    for cells, lookahead, min_count in itertools.product(args.cells, args.lookahead, args.min_count):
        key = f"cells={cells} lookahead={lookahead} min_count={min_count}"
        if key in done:
            continue
        agent = HierarchicalSC(model, n_cells=cells, lookahead=lookahead, min_count=min_count, seed=args.seed)
        named = named_tasks(agent, args.episodes, args.seed)
        free = success_on_free_goals(agent, goals_xy, args.episodes, args.seed)
        done[key] = {"cells": cells, "lookahead": lookahead, "min_count": min_count,
                     "goal_success": named["goal_success"], "reach_return": named["reach_return"],
                     "free_goal_success": float(np.mean(free)), "edges": len(agent.cell_graph.sources),
                     "commit": revision, "machine": machine}
        print(key, done[key], flush=True)
        write_json(json_path, {"model": str(args.model), "seed": args.seed, "episodes": args.episodes, "rows": done})
    lines = ["# Planner settings (plan mode, one model)", "",
             f"`python benchmarks/studies/planner_sweep.py --model {args.model} --seed {args.seed} --cells "
             f"{' '.join(map(str, args.cells))} --lookahead {' '.join(map(str, args.lookahead))} --episodes "
             f"{args.episodes} --free-goals {args.free_goals}"
             + (f" --dataset {args.dataset}" if args.dataset else "")
             + (f" --results {args.results}" if args.results != RESULTS else "") + "`: "
             f"{args.episodes} episodes "
             f"per goal from the URLB start; {args.free_goals} goals drawn in the free space.", "",
             "| cells | lookahead | min count | edges | 20 goals | free-space goals | reach return |",
             "|---:|---:|---:|---:|---:|---:|---:|"]
    for row in done.values():
        lines.append(f"| {row['cells']} | {row['lookahead']} | {row['min_count']} | {row['edges']} | "
                     f"{100 * row['goal_success']:.0f}% | {100 * row['free_goal_success']:.0f}% | "
                     f"{row['reach_return']:.1f} |")
    recorded = [row for row in done.values() if "commit" in row]
    commits = sorted({revision_label(r["commit"]) for r in recorded})
    machines = sorted({machine_line(r["machine"]) for r in recorded})
    lines += ["", f"Commit: {', '.join(commits) or 'not recorded'}. Machine: {'; '.join(machines) or 'not recorded'}."]
    write_text(args.results.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
