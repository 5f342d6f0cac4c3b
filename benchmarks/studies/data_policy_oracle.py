"""What RND data buys over random and OU play, in returns: the oracle trained on each, at the presets' sizes.

``results/dataset_coverage/dataset_coverage.md`` measures what each collection policy visits; this measures what
an agent can learn from it. Per DMC domain and collection policy (``random``, ``ou``, ``rnd``), the grid's
``oracle`` (SB3 TD3 trained offline on the task's true reward, one per task, cpu preset: same size, gradient steps
and networks as the grid's) on a dataset of the preset's size collected by that policy (dataset seed 0), per
training seed, beside a uniformly random policy.

The ``rnd`` column is the grid's own oracle (the preset's data is RND): read from ``results/zero_shot``,
not retrained. The other policies' job results live under ``results/data_policy_oracle/<policy>/`` (committed,
so the benchmark resumes on a fresh checkout: the runner skips finished jobs, and a (task, seed) that
``results/data_policy_oracle/data_policy_oracle.json`` already holds from before per-job results were kept is not
rerun), their models under ``runs/data_policy_oracle/<policy>/``, their datasets under ``data/zero_shot`` beside
the grid's.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/data_policy_oracle.py --envs walker cheetah quadruped --seeds 0 1 2``
(per task ~4 min of one idle thread on walker and cheetah, ~9 on quadruped). Writes
``results/data_policy_oracle/data_policy_oracle.{json,md}`` after each domain.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import sc_envs
from sb3_sc.common.envs import resolve_env_id
from sb3_sc.common.io import write_json, write_text
from sb3_sc.experiments import make_jobs, run_zero_shot
from sb3_sc.experiments.grid import result_path
from sb3_sc.experiments.provenance import git_revision
from sb3_sc.zoo import load_preset

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
GRID = RESULTS / "zero_shot"
JOBS = RESULTS / "data_policy_oracle"
RUNS = ROOT / "runs" / "data_policy_oracle"
DATA = ROOT / "data" / "zero_shot"
PRESET_POLICY = "rnd"  # what the cpu presets collect: its oracle is the grid's
POLICIES = ("random", "ou", "rnd")


def data_overrides(env: str, policy: str) -> dict[str, Any]:
    """The preset's dataset entry with another collection policy (same size)."""
    return {"dataset": {**load_preset(resolve_env_id(env, domains=True), "cpu")["dataset"], "policy": policy}}


def job_returns(out: Path, env: str, algo: str, seeds: list[int],
                overrides: dict[str, Any] | None) -> dict[str, dict[str, float]]:
    """``{task: {seed: mean return}}`` of the finished jobs of ``algo`` that these settings key, under ``out``."""
    returns: dict[str, dict[str, float]] = {}
    for job in make_jobs([env], [algo], seeds, overrides=overrides):
        path = result_path(out, job)
        if path.exists():
            for task, scores in json.loads(path.read_text())["tasks"].items():
                returns.setdefault(task, {})[str(job.seed)] = scores["return"]
    return returns


def merged(before: dict[str, dict[str, float]], now: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    """``{task: {seed: return}}`` of both, ``now``'s value where both have one."""
    return {task: {**before.get(task, {}), **now.get(task, {})} for task in {**before, **now}}


def run_domain(env: str, seeds: list[int], episodes: int, policies: tuple[str, ...], report_only: bool,
               previous: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every policy's oracle returns on ``env`` (training what is missing) and the random policy's.

    :param previous: this domain's entry of the last ``data_policy_oracle.json``: its returns count as done
        and are kept (the seeds not run now too) when its dataset size is the preset's
    """
    steps = data_overrides(env, PRESET_POLICY)["dataset"]["steps"]
    kept = previous if previous and previous["data_steps"] == steps else {"oracle": {}, "random_policy": {}}
    before = kept["oracle"]
    columns = dict(before)  # the policies not run now keep their returns
    for policy in policies:
        if policy == PRESET_POLICY:  # the grid's own jobs: read, not retrained
            columns[policy] = merged(before.get(policy, {}), job_returns(GRID, env, "oracle", seeds, None))
            continue
        overrides = data_overrides(env, policy)
        done = merged(before.get(policy, {}), job_returns(JOBS / policy, env, "oracle", seeds, overrides))
        for seed in [] if report_only else seeds:
            missing = [t for t in sc_envs.tasks(sc_envs.domain_of(env)) if str(seed) not in done.get(t, {})]
            if missing:
                run_zero_shot([env], ["oracle"], [seed], out=JOBS / policy, runs=RUNS / policy, data=DATA,
                              overrides=overrides, tasks=missing, episodes=episodes)
                done = merged(done, job_returns(JOBS / policy, env, "oracle", [seed], overrides))
        columns[policy] = done
    random_policy = merged(kept["random_policy"], job_returns(GRID, env, "random", seeds, None))
    columns = {p: columns[p] for p in POLICIES if p in columns}  # benchmark order
    return {"data_steps": steps, "oracle": columns, "random_policy": random_policy, "commit": git_revision()}


def cell(runs: dict[str, float] | None) -> str:
    """``mean (seed 0 / seed 1 / ...)``, ``value (seed k)`` for one seed; blank when nothing has run."""
    if not runs:
        return ""
    seeds = sorted(runs, key=int)
    values = [runs[s] for s in seeds]
    mean = f"{sum(values) / len(values):.1f}"
    return f"{mean} (seed {seeds[0]})" if len(values) == 1 else f"{mean} ({' / '.join(f'{v:.0f}' for v in values)})"


def markdown(result: dict[str, dict[str, Any]], command: str) -> str:
    lines = ["# The oracle on RND, random and OU data", "",
             f"`{command}`", "",
             "Per task, the return (10 episodes from the standard reset) of SB3's TD3 trained offline on the task's "
             "true reward (the zero-shot grid's oracle, cpu preset: its gradient steps, networks and dataset size) "
             "on a dataset collected by each policy (dataset seed 0), mean over training seeds with each seed's "
             "return in parentheses; `random policy`: uniform actions, no training. `rnd` is the grid's oracle "
             "(results/zero_shot); blank: not run yet. Each job's file (results/data_policy_oracle/<policy>/jobs, "
             "results/zero_shot/jobs for rnd) records the digest of the dataset it trained on. What each dataset "
             "visits: results/dataset_coverage/dataset_coverage.md.", ""]
    for domain, entry in result.items():
        policies = list(entry["oracle"])
        lines += [f"## {domain} ({entry['data_steps']:,} transitions per dataset)", "",
                  "| task | random policy | " + " | ".join(f"oracle on {p}" for p in policies) + " |",
                  "|---|---:|" + "---:|" * len(policies)]
        for task in sc_envs.tasks(domain):
            cells = [cell(entry["oracle"][p].get(task)) for p in policies]
            if any(cells):
                lines.append(f"| {task} | {cell(entry['random_policy'].get(task))} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["walker", "cheetah", "quadruped"])
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--report-only", action="store_true", help="tabulate what is finished, run nothing")
    args = parser.parse_args()
    for env in args.envs:
        if sc_envs.geometry(sc_envs.domain_of(env)) is not None:
            parser.error(f"{env}: a maze; its datasets start anywhere in the free space (dataset_coverage.md "
                         "compares the policies from the URLB start)")
    path = JOBS / "data_policy_oracle.json"
    result: dict[str, dict[str, Any]] = json.loads(path.read_text()) if path.exists() else {}
    command = ("OMP_NUM_THREADS=1 python benchmarks/studies/data_policy_oracle.py --envs " + " ".join(args.envs)
               + " --seeds " + " ".join(map(str, args.seeds)))
    for env in args.envs:
        domain = sc_envs.domain_of(env)
        result[domain] = run_domain(env, args.seeds, args.episodes, tuple(args.policies), args.report_only,
                                    result.get(domain))
        result = {d: result[d] for d in sc_envs.DOMAINS if d in result}  # benchmark order
        write_json(path, result)
        write_text(JOBS / "data_policy_oracle.md", markdown(result, command))
    print((JOBS / "data_policy_oracle.md").read_text())


if __name__ == "__main__":
    main()
