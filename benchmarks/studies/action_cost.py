"""Can SC pay an action cost it cannot see? Reacher's own reward, -||fingertip - target|| - ||a||^2.

SC's reward features are clusters of next states, so Eq. (10) fits Reacher's reward poorly on random-action data,
where the action's cost is most of the reward's variance (``results/reward_resolution/``). Fitting the cost beside
the clusters, r ~ phi(s').w + c ||a||^2 by least squares on the reward samples (their actions are in the dataset),
gives w the reward's state part and c its action part (``sb3_sc.CostAwareSC``). This study acts on a foreign-env
suite's Reacher model (one seed) in three ways, 10 episodes each from the suite's evaluation seeds:

- ``plain w``: Eq. (10) on the env's reward, pi(s; w) (the suite's row);
- ``state w``: w of the joint fit, pi(s; w);
- ``state w, cost-aware``: ``CostAwareSC``, the action among pi(s; w) scaled by 0, 0.1, ..., 1 and 64 uniform ones
  that maximises psi(s, a; w).w + c ||a||^2, the cost paid now on top of the USFA's value.

It also reports, at the states the ``state w`` policy visits, the spread of psi(s, alpha pi(s; w); w).w over the
scales alpha in [0, 1], beside the spread of the cost over the same actions: how much the USFA values moving.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/action_cost.py --seed <k>`` (minutes; needs the suite's Reacher
run of that seed, ``foreign_envs.py run --rows reacher --seeds <k>``). Writes ``results/action_cost/``: a json per
seed, and README.md over every seed measured, with the share of the suite oracle's gain over random actions.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from foreign_envs import ROOT, ROWS, evaluation_seed, run_folder

from sb3_sc import SCTD3, CostAwareSC, OfflineDataset, make_env
from sb3_sc.common.datasets import reward_sample_indices
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import describe_machine, machine_line
from sb3_sc.experiments.provenance import git_revision, revision_label
from sb3_sc.sctd3.cost_aware import SCALES

RESULTS = ROOT / "results" / "action_cost"
AGENTS = ("plain w", "state w", "state w, cost-aware", "random")  # the ways of acting, in the report's order
Policy = Callable[[np.ndarray], np.ndarray]


def scaled(action: np.ndarray) -> np.ndarray:
    """``action`` scaled by each of SCALES, (len(SCALES), action_dim)."""
    return (SCALES[:, None] * action[None]).astype(np.float32)


def squared(actions: np.ndarray) -> np.ndarray:
    return (actions.astype(np.float64) ** 2).sum(-1)


def episodes(policy: Policy, seed: int, n: int, probe: CostAwareSC | None = None) -> dict[str, Any]:
    """``n`` Reacher episodes: the return and its parts; with ``probe`` (the agent whose task ``policy`` acts on),
    the spreads of psi(s, a; w).w and of the cost over ``policy``'s action scaled, at every visited state."""
    env = make_env("Reacher-v5")
    totals: dict[str, list[float]] = {"return": [], "reward_dist": [], "reward_ctrl": []}
    value_spread, cost_spread = [], []
    for i in range(n):
        obs, _ = env.reset(seed=seed + i)
        sums, done = dict.fromkeys(totals, 0.0), False
        while not done:
            action = policy(obs)
            if probe is not None:
                actions = scaled(action)
                cost = probe.cost * squared(actions)
                value_spread.append(float(np.ptp(probe.values(obs, actions) - cost)))
                cost_spread.append(float(np.ptp(cost)))
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            for key, value in (("return", reward), ("reward_dist", info["reward_dist"]),
                               ("reward_ctrl", info["reward_ctrl"])):
                sums[key] += float(value)
        for key in totals:
            totals[key].append(sums[key])
    out: dict[str, Any] = {key: float(np.mean(values)) for key, values in totals.items()}
    if probe is not None:
        out["value_spread"], out["cost_spread"] = float(np.mean(value_spread)), float(np.mean(cost_spread))
    return out


def measure(model: SCTD3, data: OfflineDataset, seed: int, n_episodes: int) -> dict[str, Any]:
    """The fits and the three ways of acting (module docstring) for one suite model."""
    idx = reward_sample_indices(len(data), 10_000, evaluation_seed(seed))
    next_obs, r, actions = data.next_observations[idx], data.rewards[idx].astype(np.float64), data.actions[idx]
    plain = model.infer_task(next_obs, r)
    agent = CostAwareSC(model, seed=seed)
    agent.set_reward(next_obs, r, actions)
    fitted = model.features(next_obs).astype(np.float64) @ agent.w + agent.cost * squared(actions)
    first = evaluation_seed(seed)

    def acting_on(task: np.ndarray) -> Policy:
        return lambda obs: model.predict(obs, deterministic=True, task=task)[0]

    return {"cost": agent.cost, "joint_fit_r2": float(1.0 - (r - fitted).var() / r.var()),
            "plain_fit_r2": model.reward_fit(next_obs, r),
            "agents": {"plain w": episodes(acting_on(plain), first, n_episodes),
                       "state w": episodes(acting_on(agent.task), first, n_episodes, probe=agent),
                       "state w, cost-aware": episodes(lambda obs: agent.predict(obs)[0], first, n_episodes),
                       "random": episodes(lambda _: model.action_space.sample(), first, n_episodes)}}


def suite_oracle(seed: int) -> float | None:
    """The suite's oracle return on Reacher for ``seed`` (``results/foreign_envs/``), None where it has none."""
    path = ROOT / "results" / "foreign_envs" / f"reacher-seed{seed}.json"
    return json.loads(path.read_text())["agents"]["oracle"]["return"] if path.is_file() else None


def report(results: list[dict[str, Any]]) -> str:
    """README.md over every seed measured: per seed the fits and each way of acting, with the share of the
    suite oracle's gain over random actions, (return - random) / (oracle - random); then the mean over seeds."""
    lines = ["# Can SC pay an action cost it cannot see? (Reacher-v5, the suite's models)", "",
             "`OMP_NUM_THREADS=1 python benchmarks/studies/action_cost.py --seed <k> --episodes 10` per seed "
             "(the suite's model and data of that seed).", "",
             "| seed | agent | return | reward_dist | reward_ctrl | gain |", "|---:|---|---:|---:|---:|---:|"]
    gains: dict[str, list[float]] = {}
    returns: dict[str, list[float]] = {}
    for result in results:
        oracle, agents = suite_oracle(result["seed"]), result["agents"]
        for name in AGENTS:
            row = agents[name]
            gain = None if oracle is None else (row["return"] - agents["random"]["return"]) / (
                oracle - agents["random"]["return"])
            if gain is not None:
                gains.setdefault(name, []).append(gain)
            returns.setdefault(name, []).append(row["return"])
            lines.append(f"| {result['seed']} | {name} | {row['return']:.1f} | {row['reward_dist']:.1f} | "
                         f"{row['reward_ctrl']:.1f} | {'-' if gain is None else f'{gain:.2f}'} |")
    lines += ["", "Mean over the seeds: " + "; ".join(
        f"{name} {np.mean(values):.1f}" + (f" (gain {np.mean(gains[name]):.2f})" if name in gains else "")
        for name, values in returns.items()) + ".", "", "Per seed:", ""]
    for result in results:
        probe = result["agents"]["state w"]
        lines.append(f"- seed {result['seed']} (commit {revision_label(result['commit'])}; "
                     f"{machine_line(result['machine'])}): Eq. (10) alone R^2 {result['plain_fit_r2']:.2f}; with the "
                     f"action's cost beside the clusters R^2 {result['joint_fit_r2']:.2f}, cost coefficient "
                     f"c = {result['cost']:.4f} (the env's is -1). At the states the `state w` policy visits, "
                     f"psi(s, alpha pi(s; w); w).w over alpha in [0, 1] spans {probe['value_spread']:.3f} on average; "
                     f"the cost c ||a||^2 over the same actions spans {probe['cost_spread']:.3f}.")
    return "\n".join([*lines, ""])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0, help="the suite seed whose model and data are read")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--runs", type=Path, help="the suite's run folders (default: foreign_envs.py's)")
    args = parser.parse_args()
    command = f"python benchmarks/studies/action_cost.py --seed {args.seed} --episodes {args.episodes}"
    revision, machine = git_revision(), describe_machine()
    folder = run_folder(ROWS["reacher"], args.seed, tiny=False)
    if args.runs is not None:
        folder = args.runs / folder.name
    if not (folder / "model.zip").is_file():
        raise SystemExit(f"no suite model at {folder / 'model.zip'}: run foreign_envs.py run --rows reacher first")
    data = OfflineDataset.load(folder / "dataset")
    model = SCTD3.load(folder / "model.zip", dataset=data, device="cpu")
    model.action_space.seed(args.seed)
    torch.manual_seed(args.seed)
    result = measure(model, data, args.seed, args.episodes)
    write_json(RESULTS / f"action_cost-seed{args.seed}.json", {"command": command, "seed": args.seed,
                                                             "commit": revision, "machine": machine, **result})
    results = [json.loads(p.read_text()) for p in sorted(RESULTS.glob("action_cost-seed*.json"))]
    write_text(RESULTS / "README.md", report(results))
    print((RESULTS / "README.md").read_text())


if __name__ == "__main__":
    main()
