"""How big must a cpu preset be for the zero-shot comparison to measure anything?

The oracle (SB3's TD3 trained offline on the task's true reward, the grid's upper reference) must
return at least twice what a uniformly random policy returns on every task, or normalising by it
means nothing. For each budget (dataset size x gradient steps) this runs the experiment runner's
``oracle`` and ``random`` jobs on the DMC domains (RND data, as the cpu presets collect it) and
tabulates the oracle / random ratio per task.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/oracle_sizing.py --envs walker cheetah quadruped
--data-steps 200000 --grad-steps 20000 --seed 0``. Resumable: each budget's jobs live under
``runs/oracle_sizing/d<steps>_g<grad>/`` (the runner skips finished ones); the table merges every
budget found there into ``results/oracle_sizing/oracle_sizing.{json,md}``, keeping the committed budgets that
are not.

``--oracle-policy`` picks the oracle's networks (a name in ``sb3_sc.experiments.ORACLE_POLICIES``; default SB3's
``MlpPolicy``, whatever the preset says, so that every row says which it measured); other than the default, it
suffixes the budget folders and the table's rows (``d<steps>_g<grad>_URLBTD3Policy``); curve files need no suffix,
their names carry the job's key.

``--curve`` trains one oracle per task to the largest ``--grad-steps`` and evaluates it at each of them on the
way (a learning curve: several budgets for the price of the largest, the same numbers as separate trainings,
tests/test_experiments.py); each task's curve is written to ``runs/oracle_sizing/curves/d<steps>/`` after each
budget, the random policy's jobs to ``runs/oracle_sizing/random/``; its rows are ``curve_d<steps>_g<grad>``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import sc_envs
from sb3_sc.common.io import write_json, write_text
from sb3_sc.experiments import ORACLE_POLICIES, evaluate_job, fit_oracle, make_jobs, oracle_model, run_zero_shot
from sb3_sc.experiments.algorithms import DEFAULT_ORACLE_POLICY, oracle_task
from sb3_sc.experiments.grid import prepare_datasets
from sb3_sc.experiments.provenance import git_revision

RUNS = Path("runs/oracle_sizing")
CURVES = RUNS / "curves"
RANDOM = RUNS / "random"
DATA = Path("data/zero_shot")
RESULTS = Path("results/oracle_sizing")
TARGET = 2.0  # the oracle's return over the random policy's, on every task


def suffix(policy: str) -> str:
    """What a folder or row name carries of the oracle's networks: nothing for the default."""
    return "" if policy == DEFAULT_ORACLE_POLICY else f"_{policy}"


def budget_folder(data_steps: int, grad_steps: int, policy: str) -> Path:
    return RUNS / f"d{data_steps}_g{grad_steps}{suffix(policy)}"


def rnd_data(data_steps: int) -> dict[str, Any]:
    return {"dataset": {"steps": data_steps, "policy": "rnd"}}


def oracle_overrides(data_steps: int, policy: str) -> dict[str, Any]:
    return {**rnd_data(data_steps), "oracle_policy": policy}


def command(envs: list[str], data_steps: int, grad_steps: list[int], seed: int, curve: bool, policy: str,
            tasks: list[str] | None = None) -> str:
    return (f"OMP_NUM_THREADS=1 python benchmarks/studies/oracle_sizing.py --envs {' '.join(envs)} "
            f"--data-steps {data_steps} "
            f"--grad-steps {' '.join(map(str, grad_steps))} --seed {seed}" + (" --curve" if curve else "")
            + (f" --oracle-policy {policy}" if suffix(policy) else "")
            + (f" --tasks {' '.join(tasks)}" if tasks else ""))


def run_budget(envs: list[str], data_steps: int, grad_steps: int, seed: int, episodes: int, policy: str) -> None:
    """The oracle (one job per task) and the random policy on every env, at one budget."""
    out = budget_folder(data_steps, grad_steps, policy)
    run_zero_shot(envs, ["oracle", "random"], [seed], episodes=episodes, out=out / "out", runs=out / "runs",
                  data=DATA, overrides={**oracle_overrides(data_steps, policy), "n_timesteps": grad_steps})


def run_curves(envs: list[str], data_steps: int, grad_steps: list[int], seed: int, episodes: int, policy: str,
               tasks: list[str] | None = None) -> None:
    """Per task, one oracle trained to the largest of ``grad_steps`` and evaluated as the grid evaluates its oracle
    jobs at each of them, written after each; a curve already complete is skipped, an incomplete one rerun from
    the start (``tasks``: only those). The random policy: the runner's jobs, under :data:`RANDOM`."""
    run_zero_shot(envs, ["random"], [seed], episodes=episodes, out=RANDOM / f"d{data_steps}" / "out",
                  runs=RANDOM / f"d{data_steps}" / "runs", data=DATA, overrides=rnd_data(data_steps))
    # keyed by the largest budget: the job is the training that the curve runs
    jobs = make_jobs(envs, ["oracle"], [seed],
                     overrides={**oracle_overrides(data_steps, policy), "n_timesteps": max(grad_steps)},
                     tasks=tasks, episodes=episodes)
    datasets = None
    for job in jobs:
        path = CURVES / f"d{data_steps}" / f"{job.name}.json"
        if path.exists() and set(json.loads(path.read_text())["returns"]) == {str(g) for g in grad_steps}:
            continue
        task = oracle_task(job)
        datasets = datasets or prepare_datasets(jobs, DATA)
        model = oracle_model(job.env_id, datasets[job.env_id], task, job.config, seed, path.with_suffix(""))
        returns: dict[str, float] = {}
        done = 0
        for steps in grad_steps:
            fit_oracle(model, steps - done)
            done = steps
            returns[str(steps)] = evaluate_job(job, model)[task]["return"]
            print(f"{job.name}: {steps} gradient steps, return {returns[str(steps)]:.1f}", flush=True)
            write_json(path, {"env_id": job.env_id, "task": task, "data_steps": data_steps, "seed": seed,
                              "policy": policy, "returns": returns, "commit": git_revision(),
                              "command": command(envs, data_steps, grad_steps, seed, True, policy, tasks)})


def finished_returns(out: Path) -> dict[str, dict[str, dict[str, float]]]:
    """``{domain: {task: {"oracle": mean return, "random": mean return}}}`` of the finished jobs under ``out``."""
    table: dict[str, dict[str, dict[str, float]]] = {}
    for path in sorted((out / "out" / "jobs").rglob("*.json")):
        result = json.loads(path.read_text())
        domain = sc_envs.domain_of(result["job"]["env_id"])
        for task, scores in result["tasks"].items():
            table.setdefault(domain, {}).setdefault(task, {})[result["job"]["algo"]] = scores["return"]
    return table


def merged_budgets(envs: list[str], seed: int) -> dict[str, dict[str, Any]]:
    """The committed table's budgets, updated with every budget's finished jobs under :data:`RUNS` and every
    curve under :data:`CURVES` (rows ``curve_d<steps>_g<grad>``, apart from the separately trained budgets).

    A budget keeps the command it was first run with; rows that are no longer on disk stay as committed.
    """
    path = RESULTS / "oracle_sizing.json"
    budgets: dict[str, dict[str, Any]] = json.loads(path.read_text()) if path.exists() else {}

    def row(name: str, data_steps: int, grad_steps: int, curve: bool, policy: str,
            run_command: str) -> dict[str, Any]:
        return budgets.setdefault(name, {"data_steps": data_steps, "grad_steps": grad_steps, "curve": curve,
                                         "policy": policy, "returns": {}, "command": run_command})

    for folder in sorted(RUNS.glob("d*_g*")):
        data_part, grad_part, *policy_part = folder.name.split("_", 2)  # d<steps>_g<grad>[_<policy>]
        data_steps, grad_steps = int(data_part[1:]), int(grad_part[1:])
        policy = policy_part[0] if policy_part else DEFAULT_ORACLE_POLICY
        budget = row(folder.name, data_steps, grad_steps, False, policy,
                     command(envs, data_steps, [grad_steps], seed, False, policy))
        for domain, tasks in finished_returns(folder).items():
            for task, scores in tasks.items():
                budget["returns"].setdefault(domain, {}).setdefault(task, {}).update(scores)
    for curve_path in sorted(CURVES.rglob("*.json")):
        curve = json.loads(curve_path.read_text())
        policy = curve.get("policy", DEFAULT_ORACLE_POLICY)  # curves written before the choice: SB3's
        for steps, value in curve["returns"].items():
            budget = row(f"curve_d{curve['data_steps']}_g{steps}{suffix(policy)}", curve["data_steps"], int(steps),
                         True, policy, curve["command"])
            domain = sc_envs.domain_of(curve["env_id"])
            budget["returns"].setdefault(domain, {}).setdefault(curve["task"], {})["oracle"] = value
    random = [finished_returns(folder) for folder in sorted(RANDOM.glob("d*"))]
    share_random_returns(budgets, random)
    return dict(sorted(budgets.items(), key=lambda item: (item[1]["data_steps"], item[1]["grad_steps"],
                                                          item[1].get("curve", False))))


def share_random_returns(budgets: dict[str, dict[str, Any]], extra: list[dict[str, Any]]) -> None:
    """The random policy trains nothing: its return on a task, measured at one budget (or in ``extra``, tables
    of :func:`finished_returns`), holds for every budget."""
    tables = [budget["returns"] for budget in budgets.values()] + extra
    for budget in budgets.values():
        for table in tables:
            for domain, tasks in table.items():
                for task, scores in tasks.items():
                    if "random" in scores:
                        budget["returns"].get(domain, {}).get(task, {}).setdefault("random", scores["random"])


def markdown(budgets: dict[str, dict[str, Any]]) -> str:
    lines = ["# Oracle sizing: how big the cpu presets must be", "",
             "The oracle (SB3 TD3 offline on the task's true reward, the grid's upper reference; batch 256, "
             "width 256, lr 3e-4, the presets' gamma/tau/target smoothing; its networks as each heading says: "
             "SB3's ReLU `MlpPolicy` or URLB's DDPG nets, `URLBTD3Policy`, LayerNorm + tanh first layer) "
             "against a uniformly random policy, "
             f"10 episodes each, seed 0. Target: oracle >= {TARGET:g}x random on every task. Data: RND "
             "(`OfflineDataset.collect(policy=\"rnd\")` at `sb3_sc.exploration.CPU_SIZES`), collected once per "
             "size with seed 0. The mazes are not sized here (their oracle is a goal reacher's job; see "
             "results/zero_shot_maze/zero_shot_maze.md).", ""]
    for budget in budgets.values():
        how = " (one training per task, evaluated on the way)" if budget.get("curve") else ""
        network = budget.get("policy", DEFAULT_ORACLE_POLICY)
        lines += [f"## {budget['data_steps']:,} RND transitions, {budget['grad_steps']:,} gradient steps, "
                  f"`{network}`{how}", "",
                  f"`{budget['command']}`", "", "| domain | task | random | oracle | oracle / random | target met |",
                  "|---|---|---:|---:|---:|:---:|"]
        for domain, tasks in budget["returns"].items():
            for task in sc_envs.tasks(domain):
                scores = tasks.get(task, {})
                if "oracle" not in scores or "random" not in scores:
                    continue
                ratio = scores["oracle"] / max(scores["random"], 1e-9)
                lines.append(f"| {domain} | {task} | {scores['random']:.1f} | {scores['oracle']:.1f} | "
                             f"{ratio:.2f} | {'yes' if ratio >= TARGET else 'no'} |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["walker", "cheetah", "quadruped"])
    parser.add_argument("--tasks", nargs="+", default=None, help="--curve: these tasks' oracles only (default: all)")
    parser.add_argument("--data-steps", type=int, nargs="+", default=[200_000])
    parser.add_argument("--grad-steps", type=int, nargs="+", default=[20_000])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--curve", action="store_true",
                        help="one oracle per task trained to the largest --grad-steps, evaluated at each")
    parser.add_argument("--oracle-policy", default=DEFAULT_ORACLE_POLICY, choices=list(ORACLE_POLICIES),
                        help="the oracle's networks (default SB3's MlpPolicy, whatever the preset says)")
    parser.add_argument("--report-only", action="store_true", help="tabulate what is finished, run nothing")
    args = parser.parse_args()
    grad_steps = sorted(set(args.grad_steps))
    if not args.report_only:
        for data_steps in args.data_steps:
            if args.curve:
                run_curves(args.envs, data_steps, grad_steps, args.seed, args.episodes, args.oracle_policy, args.tasks)
            else:
                for steps in grad_steps:
                    run_budget(args.envs, data_steps, steps, args.seed, args.episodes, args.oracle_policy)
    budgets = merged_budgets(args.envs, args.seed)
    write_json(RESULTS / "oracle_sizing.json", budgets)
    write_text(RESULTS / "oracle_sizing.md", markdown(budgets))
    print((RESULTS / "oracle_sizing.md").read_text())


if __name__ == "__main__":
    main()
