"""Can SC pay an action cost it cannot see? Reacher's own reward, -||fingertip - target|| - ||a||^2.

SC's reward features are clusters of next states, so Eq. (10) fits Reacher's reward poorly on random-action data,
where the action's cost is most of the reward's variance (``results/reward_resolution/``). Fitting the cost beside
the clusters, r ~ phi(s').w + c ||a||^2 by least squares on the reward samples (their actions are in the dataset),
gives w the reward's state part and c its action part. This study acts on a foreign-env suite's Reacher
model (one seed) in three ways, 10 episodes each from the suite's evaluation seeds:

- ``plain w``: Eq. (10) on the env's reward, pi(s; w) (the suite's row);
- ``state w``: w of the joint fit, pi(s; w);
- ``state w, cost-aware``: the action among pi(s; w) scaled by 0, 0.1, ..., 1 and 64 uniform ones that maximises
  psi(s, a; w).w + c ||a||^2, the cost paid now on top of the USFA's value.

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

from sb3_sc import SCTD3, OfflineDataset, make_env
from sb3_sc.common.datasets import reward_sample_indices
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import describe_machine, machine_line
from sb3_sc.common.tasks import cluster_mean_task, normalize_task
from sb3_sc.experiments.provenance import git_revision, revision_label

RESULTS = ROOT / "results" / "action_cost"
SCALES = np.linspace(0.0, 1.0, 11)
AGENTS = ("plain w", "state w", "state w, cost-aware", "random")  # the ways of acting, in the report's order
Policy = Callable[[np.ndarray], np.ndarray]


def joint_fit(phi: np.ndarray, cost: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least squares r ~ phi.w + c cost (phi one-hot, so w is Eq. 10 on r - c cost): (w, c, R^2)."""
    design = np.concatenate([phi, cost[:, None]], 1)
    solution = np.linalg.lstsq(design, r, rcond=None)[0]
    residual = r - design @ solution
    return solution[:-1], float(solution[-1]), float(1.0 - residual.var() / r.var())


class Acting:
    """The model acting on one task: pi(s; w), or the cost-aware choice among candidate actions."""

    def __init__(self, model: SCTD3, w: np.ndarray, cost: float, seed: int) -> None:
        self.model, self.w = model, w
        self.task = normalize_task(torch.as_tensor(w, dtype=torch.float32), center=True)
        self.cost, self.rng = cost, np.random.default_rng(seed)

    def pi(self, obs: np.ndarray) -> np.ndarray:
        return self.model.predict(obs, deterministic=True, task=self.task.numpy())[0]

    def values(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """psi(s, a; w).w (w unnormalised: in the reward's units) per candidate action."""
        states = np.repeat(obs[None], len(actions), 0)
        psi = self.model.successor_clusters(states, task=self.task.numpy(), actions=actions)
        return psi.astype(np.float64) @ self.w

    @staticmethod
    def scaled(action: np.ndarray) -> np.ndarray:
        """``action`` scaled by each of SCALES, (len(SCALES), action_dim)."""
        return (SCALES[:, None] * action[None]).astype(np.float32)

    def cost_aware(self, obs: np.ndarray) -> np.ndarray:
        uniform = self.rng.uniform(-1.0, 1.0, (64, self.model.action_space.shape[0])).astype(np.float32)
        candidates = np.concatenate([self.scaled(self.pi(obs)), uniform])
        scores = self.values(obs, candidates) + self.cost * (candidates.astype(np.float64) ** 2).sum(1)
        return candidates[int(np.argmax(scores))]


def episodes(policy: Policy, seed: int, n: int, probe: Acting | None = None) -> dict[str, Any]:
    """``n`` Reacher episodes: the return and its parts; with ``probe`` (the Acting whose ``pi`` is ``policy``),
    the value and cost spreads over the scaled actions at every visited state."""
    env = make_env("Reacher-v5")
    totals: dict[str, list[float]] = {"return": [], "reward_dist": [], "reward_ctrl": []}
    value_spread, cost_spread = [], []
    for i in range(n):
        obs, _ = env.reset(seed=seed + i)
        sums, done = dict.fromkeys(totals, 0.0), False
        while not done:
            action = policy(obs)
            if probe is not None:
                actions = probe.scaled(action)
                value_spread.append(float(np.ptp(probe.values(obs, actions))))
                cost_spread.append(float(np.ptp(probe.cost * (actions.astype(np.float64) ** 2).sum(1))))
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
    r = data.rewards[idx].astype(np.float64)
    squared_action = (data.actions[idx].astype(np.float64) ** 2).sum(1)
    phi = model.features(data.next_observations[idx]).astype(np.float64)
    counts, sums = torch.as_tensor(phi.sum(0)), torch.as_tensor((phi * r[:, None]).sum(0))
    plain = cluster_mean_task(counts, sums).numpy()
    state_w, cost, joint_r2 = joint_fit(phi, squared_action, r)
    plain_act, state_act = Acting(model, plain, 0.0, seed), Acting(model, state_w, cost, seed)
    first = evaluation_seed(seed)
    return {"cost": cost, "joint_fit_r2": joint_r2, "plain_fit_r2": model.reward_fit(data.next_observations[idx], r),
            "agents": {"plain w": episodes(plain_act.pi, first, n_episodes),
                       "state w": episodes(state_act.pi, first, n_episodes, probe=state_act),
                       "state w, cost-aware": episodes(state_act.cost_aware, first, n_episodes),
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
