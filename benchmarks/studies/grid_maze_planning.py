"""The planning agent on the zero-shot grid's own maze models, evaluated exactly as the grid evaluates.

The grid's ``sc`` row on the maze is the plain SC policy pi(s; w), which rarely leaves the start room
(README, "Long horizons"). The library's answer is :class:`~sb3_sc.HierarchicalSC` built on the same model:
its clusters choose where to go, its goal reacher drives through the data's transition graph. Per seed of the
grid's finished ``sc`` maze jobs (cpu preset, no overrides, the grid's four reach tasks), this loads the saved
model, builds the planning agent (default settings: ``plan`` mode on the mazes) on the grid's dataset, and
evaluates it with the grid's protocol (``evaluate_job``: the job's tasks, episodes, seed and reward samples),
beside the plain policy's committed result. No training: a few minutes per seed.

Run: ``python benchmarks/studies/grid_maze_planning.py --seeds 0 1 2`` (after the grid's maze ``sc`` jobs).
Writes ``results/grid_maze_planning/grid_maze_planning.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from sb3_sc import SCTD3, HierarchicalSC
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.experiments import Job, evaluate_job, make_jobs
from sb3_sc.experiments.grid import prepare_datasets, result_path
from sb3_sc.experiments.provenance import git_revision
from sc_envs import point_mass_maze

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
ENV = "SC/point_mass_maze-v0"
TASKS = tuple(point_mass_maze.REACH_TARGETS)  # the grid's maze tasks (its --tasks)


def seed_rows(job: Job, data: OfflineDataset, grid_out: Path, grid_runs: Path) -> dict[str, Any] | None:
    """The plain policy's and the planning agent's per-task return and success on one grid job (None: it has
    not run)."""
    result, model_path = result_path(grid_out, job), grid_runs / job.name / "model.zip"
    if not (result.exists() and model_path.exists()):
        print(f"seed {job.seed}: the grid's job {job.name} has not run (no {result} or {model_path})")
        return None
    agent = HierarchicalSC(SCTD3.load(model_path, dataset=data, device="cpu"), seed=job.seed)  # graphs: its data
    planned = evaluate_job(job, agent)
    plain = json.loads(result.read_text())["tasks"]
    return {"job": job.name, "mode": agent.mode, "sc": plain, "plan": planned}


def markdown(rows: dict[str, dict[str, Any]], command: str) -> str:
    seeds = sorted(rows, key=int)
    lines = ["# The planning agent on the grid's maze models", "", f"`{command}`", "",
             "Per seed of the zero-shot grid's `sc` jobs on SC/point_mass_maze-v0 (results/zero_shot): `sc`, the "
             "plain policy pi(s; w) (the grid's row); `plan`, HierarchicalSC built on the same saved model and "
             "dataset (default settings), evaluated with the grid's protocol (10 episodes from the URLB start, "
             "w inferred from the grid's 10,000 reward samples). Return, and success (share of episodes that "
             "reach the target room's goal region) in parentheses.", "",
             "| task | " + " | ".join(f"seed {s}: sc | seed {s}: plan" for s in seeds) + " | mean sc | mean plan |",
             "|---|" + "---:|" * (2 * len(seeds) + 2)]
    for task in TASKS:
        cells: list[str] = []
        means: dict[str, list[float]] = {"sc": [], "plan": []}
        for seed in seeds:
            for agent in ("sc", "plan"):
                scores = rows[seed][agent][task]
                means[agent].append(scores["return"])
                cells.append(f"{scores['return']:.1f} ({scores['success']:.0%})")
        lines.append(f"| {task} | " + " | ".join(cells) + " | "
                     + " | ".join(f"{sum(v) / len(v):.1f}" for v in means.values()) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--grid-out", type=Path, default=RESULTS / "zero_shot", help="the grid's --out")
    parser.add_argument("--grid-runs", type=Path, default=ROOT / "runs" / "zero_shot", help="the grid's --runs")
    parser.add_argument("--grid-data", type=Path, default=ROOT / "data" / "zero_shot", help="the grid's --data")
    args = parser.parse_args()
    path = RESULTS / "grid_maze_planning" / "grid_maze_planning.json"
    rows: dict[str, dict[str, Any]] = json.loads(path.read_text()) if path.exists() else {}
    jobs = make_jobs([ENV], ["sc"], args.seeds, tasks=TASKS)
    (data,) = prepare_datasets(jobs[:1], args.grid_data).values()  # one dataset serves every seed
    for job in jobs:
        row = seed_rows(job, data, args.grid_out, args.grid_runs)
        if row is not None:
            rows[str(job.seed)] = {**row, "commit": git_revision()}
    if not rows:
        raise SystemExit("no finished grid sc job on the maze yet")
    command = "python benchmarks/studies/grid_maze_planning.py --seeds " + " ".join(sorted(rows, key=int))
    write_json(path, rows)
    write_text(RESULTS / "grid_maze_planning" / "grid_maze_planning.md", markdown(rows, command))
    print((RESULTS / "grid_maze_planning" / "grid_maze_planning.md").read_text())


if __name__ == "__main__":
    main()
