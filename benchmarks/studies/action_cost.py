"""Can SC pay an action cost it cannot see? Reacher's own reward, -||fingertip - target|| - ||a||^2.

SC's reward features are clusters of next states, so Eq. (10) fits Reacher's reward poorly on random-action data,
where the action's cost is most of the reward's variance (``results/reward_resolution/``). Fitting the cost beside
the clusters, r ~ phi(s').w + c ||a||^2 by least squares on the reward samples (their actions are in the dataset),
gives w the reward's state part and c its action part. This study acts on the foreign-env suite's seed-0 Reacher
model in three ways, 10 episodes each from the suite's evaluation seeds:

- ``plain w``: Eq. (10) on the env's reward, pi(s; w) (the suite's row);
- ``state w``: w of the joint fit, pi(s; w);
- ``state w, cost-aware``: the action among pi(s; w) scaled by 0, 0.1, ..., 1 and 64 uniform ones that maximises
  psi(s, a; w).w + c ||a||^2, the cost paid now on top of the USFA's value.

It also reports, at the states the ``state w`` policy visits, the spread of psi(s, alpha pi(s; w); w).w over the
scales alpha in [0, 1], beside the spread of the cost over the same actions: how much the USFA values moving.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/action_cost.py`` (minutes; needs the suite's seed-0 Reacher run,
``foreign_envs.py run --rows reacher --seeds 0``). Writes ``results/action_cost/`` (README.md and json).
"""

from __future__ import annotations

import argparse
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


def report(result: dict[str, Any], command: str, revision: dict[str, Any], machine: dict[str, Any]) -> str:
    agents = result["agents"]
    lines = ["# Can SC pay an action cost it cannot see? (Reacher-v5, the suite's seed-0 model)", "",
             f"`{command}`", "", f"Commit {revision_label(revision)}; {machine_line(machine)}.", "",
             f"Reward fit on the 10,000 reward samples: Eq. (10) alone R^2 {result['plain_fit_r2']:.2f}; with the "
             f"action's cost beside the clusters R^2 {result['joint_fit_r2']:.2f}, cost coefficient "
             f"c = {result['cost']:.4f} (the env's is -1).", "",
             "| agent | return | reward_dist | reward_ctrl |", "|---|---:|---:|---:|"]
    for name, row in agents.items():
        lines.append(f"| {name} | {row['return']:.1f} | {row['reward_dist']:.1f} | {row['reward_ctrl']:.1f} |")
    probe = agents["state w"]
    lines += ["", f"At the states the `state w` policy visits, psi(s, alpha pi(s; w); w).w over alpha in [0, 1] spans "
              f"{probe['value_spread']:.3f} on average; the cost c ||a||^2 over the same actions spans "
              f"{probe['cost_spread']:.3f}.", ""]
    return "\n".join(lines)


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
    write_json(RESULTS / "action_cost.json", {"command": command, "commit": revision, "machine": machine,
                                              **result})
    write_text(RESULTS / "README.md", report(result, command, revision, machine))
    print((RESULTS / "README.md").read_text())


if __name__ == "__main__":
    main()
