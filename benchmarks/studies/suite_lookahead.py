"""The planning agent's lookahead on the foreign-env suite's PointMaze models (see ``results/planner_sweep/``).

The suite (``foreign_envs.py``) measures the planning agent at its default ``lookahead``; this study evaluates the
same saved models again, with the suite's own episodes (the env's random goals and starts, the suite's evaluation
seeds), at other lookaheads, so that a change of the default can be judged on envs that are not ours. The default's
own row is the suite's stored result, which this evaluation reproduces.

Resumable: each (row, seed, lookahead) is written to ``results/planner_sweep/suite_lookahead.json`` as it finishes.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/suite_lookahead.py --lookahead 1 2`` (minutes per model).
"""

from __future__ import annotations

import argparse
import json
from functools import partial
from typing import Any

import torch
from foreign_envs import ROOT, ROWS, evaluation_seed, result_path, run_folder

from sb3_sc import SCTD3, HierarchicalSC, OfflineDataset, make_env
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import describe_machine, machine_line
from sb3_sc.evaluation import evaluate_on_env
from sb3_sc.experiments.provenance import git_revision, revision_label

RESULTS = ROOT / "results" / "planner_sweep" / "suite_lookahead"
GOAL_ROWS = [name for name, row in ROWS.items() if row.goals]


def report(done: dict[str, Any]) -> str:
    lines = ["# The planning agent's lookahead on the foreign-env suite's PointMaze models", "",
             "`OMP_NUM_THREADS=1 python benchmarks/studies/suite_lookahead.py`. Success over the suite's 20 episodes "
             "(the env's own goals and starts) and the mean return; `3 (the suite)`: the suite's stored result, at "
             "the default.", "",
             "| row | seed | lookahead | success | return | commit |", "|---|---:|---|---:|---:|---|"]
    for key in sorted(done):
        r = done[key]
        lines.append(f"| {r['row']} | {r['seed']} | {r['lookahead']} | {100 * r['success']:.0f}% | {r['return']:.1f} | "
                     f"{revision_label(r['commit'])} |")
    machines = sorted({machine_line(r["machine"]) for r in done.values() if "machine" in r})
    lines += ["", f"Machine: {'; '.join(machines) or 'not recorded'}.", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lookahead", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--rows", nargs="+", default=GOAL_ROWS, choices=GOAL_ROWS)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    torch.set_num_threads(1)
    json_path = RESULTS.with_suffix(".json")
    done: dict[str, Any] = json.loads(json_path.read_text()) if json_path.exists() else {}
    revision, machine = git_revision(), describe_machine()
    for name in args.rows:
        row = ROWS[name]
        for seed in args.seeds:
            stored_path, folder = result_path(name, seed, tiny=False), run_folder(row, seed, tiny=False)
            if not stored_path.exists() or not (folder / "model.zip").is_file():
                print(f"skipped {name} seed {seed}: no suite result or model")
                continue
            stored = json.loads(stored_path.read_text())
            done[f"{name}-seed{seed}-suite"] = {"row": name, "seed": seed, "lookahead": "3 (the suite)",
                                                  "success": stored["agents"]["planning"]["success"],
                                                  "return": stored["agents"]["planning"]["return"],
                                                  "commit": stored["commit"]}
            model = None
            for lookahead in args.lookahead:
                key = f"{name}-seed{seed}-lookahead{lookahead}"
                if key in done:
                    continue
                if model is None:
                    model = SCTD3.load(folder / "model.zip", dataset=OfflineDataset.load(folder / "dataset"),
                                       device="cpu")
                agent = HierarchicalSC(model, seed=seed, lookahead=lookahead)
                result = evaluate_on_env(agent, partial(make_env, row.env_id), reward_of=row.reward,
                                         n_episodes=row.episodes, seed=evaluation_seed(seed))
                done[key] = {"row": name, "seed": seed, "lookahead": lookahead, "success": result["success"],
                             "return": result["return"], "commit": revision, "machine": machine}
                print(key, done[key]["success"], round(done[key]["return"], 1), flush=True)
                write_json(json_path, done)
                write_text(RESULTS.with_suffix(".md"), report(done))
    write_json(json_path, done)
    write_text(RESULTS.with_suffix(".md"), report(done))


if __name__ == "__main__":
    main()
