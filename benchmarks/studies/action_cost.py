"""Can SC pay an action cost it cannot see? The env's own reward with a control cost: Reacher's
-||fingertip - target|| - ||a||^2, MountainCarContinuous' +100 at the flag - 0.1 ||a||^2.

SC's reward features are clusters of next states, so Eq. (10) fits such a reward poorly on random-action data,
where the action's cost is most of the reward's variance (``results/reward_resolution/``). Fitting the cost beside
the clusters, r ~ phi(s').w + c ||a||^2 by least squares on the reward samples (their actions are in the dataset),
gives w the reward's state part and c its action part (``sb3_sc.CostAwareSC``). This study acts on a foreign-env
suite's model (one row, one seed: ``reacher``, ``mountaincar`` or ``mountaincar_ou``) in three ways, 10 episodes
each from the suite's evaluation seeds:

- ``plain w``: Eq. (10) on the env's reward, pi(s; w) (the suite's row);
- ``state w``: w of the joint fit, pi(s; w);
- ``state w, cost-aware``: ``CostAwareSC``, the action among pi(s; w) scaled by 0, 0.1, ..., 1 and 64 uniform ones
  that maximises psi(s, a; w).w + c ||a||^2, the cost paid now on top of the USFA's value.

It also reports, at the states the ``state w`` policy visits, the spread of psi(s, alpha pi(s; w); w).w over the
scales alpha in [0, 1], beside the spread of the cost over the same actions: how much the USFA values moving.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/action_cost.py --row reacher --seed <k>`` (minutes; needs the
suite's run of that row and seed, ``foreign_envs.py run --rows reacher --seeds <k>``). Writes
``results/action_cost/``: a json per row and seed, and README.md over all, with the share of the suite oracle's gain
over random actions.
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
OWN_REWARD_ROWS = ("reacher", "mountaincar", "mountaincar_ou")  # the suite's rows on the env's own reward
AGENTS = ("plain w", "state w", "state w, cost-aware", "random")  # the ways of acting, in the report's order
Policy = Callable[[np.ndarray], np.ndarray]


def scaled(action: np.ndarray) -> np.ndarray:
    """``action`` scaled by each of SCALES, (len(SCALES), action_dim)."""
    return (SCALES[:, None] * action[None]).astype(np.float32)


def squared(actions: np.ndarray) -> np.ndarray:
    return (actions.astype(np.float64) ** 2).sum(-1)


def episodes(env_id: str, policy: Policy, seed: int, n: int, probe: CostAwareSC | None = None) -> dict[str, Any]:
    """``n`` episodes: the return and its parts (the env's ``info["reward_*"]``); with ``probe`` (the agent whose
    task ``policy`` acts on), the spreads of psi(s, a; w).w and of the cost over ``policy``'s action scaled, at
    every visited state."""
    env = make_env(env_id)
    totals: dict[str, list[float]] = {"return": []}
    value_spread, cost_spread = [], []
    for i in range(n):
        obs, _ = env.reset(seed=seed + i)
        sums, done = {"return": 0.0}, False
        while not done:
            action = policy(obs)
            if probe is not None:
                actions = scaled(action)
                cost = probe.cost * squared(actions)
                value_spread.append(float(np.ptp(probe.values(obs, actions) - cost)))
                cost_spread.append(float(np.ptp(cost)))
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            sums["return"] += float(reward)
            for key in (k for k in info if k.startswith("reward_")):
                sums[key] = sums.get(key, 0.0) + float(info[key])
        for key, value in sums.items():
            totals.setdefault(key, []).append(value)
    out: dict[str, Any] = {key: float(np.mean(values)) for key, values in totals.items()}
    if probe is not None:
        out["value_spread"], out["cost_spread"] = float(np.mean(value_spread)), float(np.mean(cost_spread))
    return out


def measure(env_id: str, model: SCTD3, data: OfflineDataset, seed: int, n_episodes: int) -> dict[str, Any]:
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
            "agents": {"plain w": episodes(env_id, acting_on(plain), first, n_episodes),
                       "state w": episodes(env_id, acting_on(agent.task), first, n_episodes, probe=agent),
                       "state w, cost-aware": episodes(env_id, lambda obs: agent.predict(obs)[0], first, n_episodes),
                       "random": episodes(env_id, lambda _: model.action_space.sample(), first, n_episodes)}}


def suite_oracle(row: str, seed: int) -> float | None:
    """The suite's oracle return on ``row`` for ``seed`` (``results/foreign_envs/``), None where it has none."""
    path = ROOT / "results" / "foreign_envs" / f"{row}-seed{seed}.json"
    return json.loads(path.read_text())["agents"]["oracle"]["return"] if path.is_file() else None


def report(results: list[dict[str, Any]]) -> str:
    """README.md over every row and seed measured: per row a table of each way of acting with the share of the
    suite oracle's gain over random actions, (return - random) / (oracle - random), the mean over its seeds, then
    per seed the fits."""
    lines = ["# Can SC pay an action cost it cannot see? (the foreign-env suite's models)", "",
             "`OMP_NUM_THREADS=1 python benchmarks/studies/action_cost.py --row <row> --seed <k> --episodes 10` per "
             "row and seed (the suite's model and data of that seed; `state w, cost-aware` is `sb3_sc.CostAwareSC`).",
             ""]
    for row in sorted({r["row"] for r in results}):
        of_row = [r for r in results if r["row"] == row]
        parts = sorted({k for r in of_row for a in r["agents"].values() for k in a if k.startswith("reward_")})
        lines += [f"## {row}", "", "| seed | agent | return | " + "".join(f"`{k}` | " for k in parts) + "gain |",
                  "|---:|---|---:|" + "---:|" * len(parts) + "---:|"]
        gains: dict[str, list[float]] = {}
        returns: dict[str, list[float]] = {}
        for result in of_row:
            oracle, agents = suite_oracle(row, result["seed"]), result["agents"]
            random_return = agents["random"]["return"]
            for name in AGENTS:
                scores = agents[name]
                gain = None if oracle is None or oracle <= random_return else (
                    (scores["return"] - random_return) / (oracle - random_return))
                if gain is not None:
                    gains.setdefault(name, []).append(gain)
                returns.setdefault(name, []).append(scores["return"])
                lines.append(f"| {result['seed']} | {name} | {scores['return']:.1f} | "
                             + "".join(f"{scores.get(k, float('nan')):.1f} | " for k in parts)
                             + f"{'-' if gain is None else f'{gain:.2f}'} |")
        lines += ["", f"Mean over {len(of_row)} seed(s): " + "; ".join(
            f"{name} {np.mean(values):.1f}" + (f" (gain {np.mean(gains[name]):.2f})" if name in gains else "")
            for name, values in returns.items()) + ".", ""]
        for result in of_row:
            probe = result["agents"]["state w"]
            lines.append(f"- seed {result['seed']} (commit {revision_label(result['commit'])}; "
                         f"{machine_line(result['machine'])}): Eq. (10) alone R^2 {result['plain_fit_r2']:.2f}; with "
                         f"the action's cost beside the clusters R^2 {result['joint_fit_r2']:.2f}, cost coefficient "
                         f"c = {result['cost']:.4f}. At the states the `state w` policy visits, psi(s, alpha pi(s; w); "
                         f"w).w over alpha in [0, 1] spans {probe['value_spread']:.3f} on average; the cost c ||a||^2 "
                         f"over the same actions spans {probe['cost_spread']:.3f}.")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--row", choices=OWN_REWARD_ROWS, default="reacher", help="the suite's row")
    parser.add_argument("--seed", type=int, default=0, help="the suite seed whose model and data are read")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--runs", type=Path, help="the suite's run folders (default: foreign_envs.py's)")
    args = parser.parse_args()
    command = (f"python benchmarks/studies/action_cost.py --row {args.row} --seed {args.seed} "
               f"--episodes {args.episodes}")
    revision, machine = git_revision(), describe_machine()
    folder = run_folder(ROWS[args.row], args.seed, tiny=False)
    if args.runs is not None:
        folder = args.runs / folder.name
    if not (folder / "model.zip").is_file():
        raise SystemExit(f"no suite model at {folder / 'model.zip'}: run foreign_envs.py run --rows {args.row} "
                         f"--seeds {args.seed} first")
    data = OfflineDataset.load(folder / "dataset")
    model = SCTD3.load(folder / "model.zip", dataset=data, device="cpu")
    model.action_space.seed(args.seed)
    torch.manual_seed(args.seed)
    result = measure(ROWS[args.row].env_id, model, data, args.seed, args.episodes)
    write_json(RESULTS / f"{args.row}-seed{args.seed}.json", {"command": command, "row": args.row, "seed": args.seed,
                                                            "commit": revision, "machine": machine, **result})
    write_text(RESULTS / "README.md", report([json.loads(p.read_text()) for p in sorted(RESULTS.glob("*-seed*.json"))]))
    print((RESULTS / "README.md").read_text())


if __name__ == "__main__":
    main()
