"""The planning agent beyond the maze: HierarchicalSC's modes against the plain SC policy on a DMC domain.

Issue 11 asks whether ``"switch"`` and ``"plan"`` help on the locomotion tasks, where a reward is not a
place to reach: where a mode is worse than ``"sc"``, paired over seeds with an interval, ``"sc"`` is
the default there. Per seed: the zero-shot grid's own ``sc`` job (``sb3-sc experiment zero-shot``:
the domain's cpu preset on the grid's dataset; run and stored in the grid's folders first if it is not
finished there or its model is gone, so this benchmark also fills the grid), whose evaluation is the
``sc`` row, then each task inferred from 10,000 relabelled reward samples and run from the env's reset
by HierarchicalSC in each other mode (its default settings). Paired over seeds: each mode's return
minus sc's, per task and in the mean over tasks, with 95% bootstrap intervals over seeds
(:func:`~sb3_sc.experiments.scores.stratified_bootstrap`).
Writes ``results/dmc_planning/<out>.{json,md}`` (default ``<domain>``) after each seed.

Run: ``python benchmarks/studies/dmc_planning.py --env SC/walker-v0 --seeds 0 1 2`` (about an hour per seed on
one core: 20,000 gradient steps, then 3 modes x 4 tasks x 10 episodes of 1,000 steps).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

import sc_envs
from sb3_sc import SCTD3, HierarchicalSC, OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.evaluation import evaluate_zero_shot
from sb3_sc.experiments.grid import make_jobs, prepare_datasets, result_path, store
from sb3_sc.experiments.job import Job
from sb3_sc.experiments.provenance import git_revision
from sb3_sc.experiments.scores import aggregate_mean, stratified_bootstrap
from sb3_sc.experiments.worker import execute

RESULTS = Path(__file__).resolve().parents[2] / "results" / "dmc_planning"
MODES = ("sc", "switch", "plan")


def grid_sc(job: Job, data: OfflineDataset, grid_out: Path, grid_runs: Path) -> tuple[SCTD3, dict[str, float]]:
    """The grid's ``sc`` job: its model and its returns per task (the job run and stored first, in-process, if
    its result or its model is missing)."""
    model_path, result = grid_runs / job.name / "model.zip", result_path(grid_out, job)
    if not (result.exists() and model_path.exists()):
        output = execute(job, data)
        store(output, grid_out, grid_runs, git_revision(), data.digest())
        if output.error is not None:
            raise RuntimeError(f"the grid's job {job.name} failed:\n{output.error}")
    returns = {task: r["return"] for task, r in json.loads(result.read_text())["tasks"].items()}
    return SCTD3.load(model_path, dataset=data), returns


def mode_returns(model: SCTD3, sc_returns: dict[str, float], env_id: str, tasks: list[str], episodes: int,
                 seed: int) -> dict[str, dict[str, float]]:
    """Mode -> task -> mean episode return: the SC policy's (the grid job's), then the planning agent's in each
    other mode, evaluated as the grid evaluates (same tasks, episodes and seed)."""
    out = {"sc": sc_returns}
    for mode in MODES[1:]:
        results = evaluate_zero_shot(HierarchicalSC(model, mode=mode, seed=seed), env_id, tasks,
                                     n_episodes=episodes, seed=seed)
        out[mode] = {task: r["return"] for task, r in results.items()}
    return out


def paired(rows: dict[int, dict[str, dict[str, float]]], mode: str, tasks: list[str]) -> dict[str, Any]:
    """``mode`` minus sc over seeds: per task and in the mean over tasks, each with a 95% interval."""
    diff = np.array([[rows[s][mode][t] - rows[s]["sc"][t] for t in tasks] for s in sorted(rows)])
    per_task = {t: stratified_bootstrap(aggregate_mean, diff[:, [i]]).as_dict() for i, t in enumerate(tasks)}
    return {"mean": stratified_bootstrap(aggregate_mean, diff).as_dict(), "tasks": per_task}


def report(env_id: str, rows: dict[int, dict[str, dict[str, float]]], tasks: list[str], command: str) -> str:
    seeds = sorted(rows)
    lines = [f"# Planning modes on {env_id} (cpu preset)", "", f"`{command}`", "",
             f"Mean return over seeds {', '.join(map(str, seeds))} (10,000 relabelled reward samples per task, "
             "from the env's reset). Paired differences from `sc` (the plain SC policy): mean over seeds and "
             "95% stratified bootstrap interval over seeds.", "",
             "| mode | " + " | ".join(tasks) + " | mean | mean - sc [95% CI] |", "|---|" + "---:|" * (len(tasks) + 2)]
    for mode in MODES:
        means = [np.mean([rows[s][mode][t] for s in seeds]) for t in tasks]
        gap = "" if mode == "sc" else "{value:.1f} [{low:.1f}, {high:.1f}]".format(**paired(rows, mode, tasks)["mean"])
        lines.append(f"| {mode} | " + " | ".join(f"{m:.1f}" for m in means) + f" | {np.mean(means):.1f} | {gap} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--env", default="SC/walker-v0")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--runs", type=Path, default=Path("runs/dmc_planning"),
                        help="per-seed returns (<domain>_seed<N>.json), reused when there")
    parser.add_argument("--grid-out", type=Path, default=Path("results/zero_shot"), help="the grid's --out")
    parser.add_argument("--grid-runs", type=Path, default=Path("runs/zero_shot"), help="the grid's --runs")
    parser.add_argument("--grid-data", type=Path, default=Path("data/zero_shot"), help="the grid's --data")
    parser.add_argument("--out", default=None, help="results/dmc_planning/<out>.{json,md} (default: <domain>)")
    args = parser.parse_args()
    domain = sc_envs.domain_of(args.env)
    tasks = list(sc_envs.tasks(domain))
    command = f"python benchmarks/studies/dmc_planning.py --env {args.env} --seeds {' '.join(map(str, args.seeds))}"
    name = args.out or domain
    rows: dict[int, dict[str, dict[str, float]]] = {}
    jobs = {job.seed: job for job in make_jobs([args.env], ["sc"], args.seeds, episodes=args.episodes)}
    data = None  # the grid's dataset, shared by the seeds' jobs: loaded once, when a seed first needs it
    for seed in args.seeds:
        seed_file = args.runs / f"{domain}_seed{seed}.json"
        if seed_file.exists():
            rows[seed] = json.loads(seed_file.read_text())
        else:
            if data is None:
                (data,) = prepare_datasets([jobs[seed]], args.grid_data).values()
            model, sc_returns = grid_sc(jobs[seed], data, args.grid_out, args.grid_runs)
            rows[seed] = mode_returns(model, sc_returns, args.env, tasks, args.episodes, seed)
            write_json(seed_file, rows[seed])
        write_json(RESULTS / f"{name}.json", {"command": command, "env_id": args.env, "episodes": args.episodes,
                                              "seeds": rows, "paired": {m: paired(rows, m, tasks) for m in MODES[1:]}})
        text = report(args.env, rows, tasks, command)
        write_text(RESULTS / f"{name}.md", text)
        print(text, flush=True)


if __name__ == "__main__":
    main()
