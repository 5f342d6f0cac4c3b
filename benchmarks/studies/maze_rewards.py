"""Beyond goals: the planning agent against the plain SC policy on maze rewards that are not a goal.

Three families of rewards of the position, drawn at random per seed:
- two goals of different value: ``goal(g1) + 0.5 goal(g2)`` (the evaluation goals' reward shape);
- a goal behind a penalised region: ``goal(g) - disc(c, 0.05)``, c on the segment from the URLB start to g;
- sums of 2-20 Gaussians (sigma 0.05) with weights in [-1, 1].
Each task is inferred from 10,000 relabelled dataset transitions (Eq. 10); the return is the sum of
the reward over the episode, from the URLB start. The modes run the same reward and start, so the
difference of returns is paired; its 95% interval is a bootstrap over (seed, reward) pairs.

Run: ``python benchmarks/studies/maze_rewards.py --seeds 0 1 2`` (the models of ``zero_shot_maze.py``, reused).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from maze_planning import ENV

from sb3_sc import SCTD3, HierarchicalSC, OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.evaluation import rollout
from sc_envs import point_mass_maze

RESULTS = Path(__file__).resolve().parents[2] / "results" / "maze_rewards" / "maze_rewards"
START = np.array(point_mass_maze.REACH_TARGETS["reach_top_left"])  # the URLB start room's centre
MODES = ("sc", "switch", "plan")
Reward = Callable[[np.ndarray], np.ndarray]


def two_goals(rng: np.random.Generator) -> Reward:
    g1, g2 = point_mass_maze.GEOMETRY.sample_free(rng, 2)
    return lambda xy: point_mass_maze.goal_reward(xy, tuple(g1)) + 0.5 * point_mass_maze.goal_reward(xy, tuple(g2))


def goal_behind_penalty(rng: np.random.Generator) -> Reward:
    goal = point_mass_maze.GEOMETRY.sample_free(rng, 1)[0]
    centre = START + rng.uniform(0.3, 0.7) * (goal - START)
    return lambda xy: (point_mass_maze.goal_reward(xy, tuple(goal))
                       - (np.linalg.norm(xy - centre, axis=-1) < 0.05).astype(np.float64))


def gaussians(rng: np.random.Generator) -> Reward:
    k = int(rng.integers(2, 21))
    centres, weights = point_mass_maze.GEOMETRY.sample_free(rng, k), rng.uniform(-1.0, 1.0, k)
    return lambda xy: (weights * np.exp(-((xy[:, None, :] - centres) ** 2).sum(-1) / (2 * 0.05**2))).sum(-1)


FAMILIES: dict[str, Callable[[np.random.Generator], Reward]] = {
    "two goals": two_goals, "goal behind a penalty": goal_behind_penalty, "sum of Gaussians": gaussians}


def episode_returns(agent: HierarchicalSC, reward: Reward, data: OfflineDataset, episodes: int, seed: int) -> float:
    """Mean return of ``reward`` over ``episodes`` from the URLB start, the task inferred from samples."""
    idx = np.random.default_rng(seed).choice(len(data), size=min(10_000, len(data)), replace=False)
    agent.set_reward(data.next_observations[idx], reward(data.physics[idx, :2]))
    run = rollout([gym.make(ENV) for _ in range(episodes)],
                  lambda obs, start: agent.predict(obs, episode_start=start)[0], seed, keep_observations=True)
    return float(np.mean([reward(o[1:, :2]).sum() for o in run.observations]))


def paired_interval(diffs: np.ndarray, seed: int = 0, n: int = 10_000) -> tuple[float, float]:
    """95% bootstrap interval of the mean of ``diffs``."""
    rng = np.random.default_rng(seed)
    means = diffs[rng.integers(0, len(diffs), (n, len(diffs)))].mean(1)
    return float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--rewards", type=int, default=5, help="rewards drawn per family and seed")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--runs", type=Path, default=Path("runs/zero_shot_maze"))
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args()
    json_path = args.results.with_suffix(".json")
    rows: dict[str, Any] = json.loads(json_path.read_text())["rows"] if json_path.exists() else {}
    for seed in args.seeds:
        if str(seed) in rows:
            continue
        sc = SCTD3.load(args.runs / f"sc_seed{seed}" / "model.zip", dataset=OfflineDataset.load(
            Path("data") / f"maze_cpu_seed{seed}"))
        agent = HierarchicalSC(sc, seed=seed)
        rng = np.random.default_rng(20_000 + seed)
        per_family: dict[str, dict[str, list[float]]] = {}
        for family, draw in FAMILIES.items():
            rewards = [draw(rng) for _ in range(args.rewards)]
            per_family[family] = {}
            for mode in MODES:
                agent.mode = mode
                per_family[family][mode] = [episode_returns(agent, r, sc.dataset, args.episodes, seed) for r in rewards]
            print(seed, family, {m: np.mean(v) for m, v in per_family[family].items()}, flush=True)
        rows[str(seed)] = per_family
        write_json(json_path, {"episodes": args.episodes, "rewards_per_family": args.rewards, "rows": rows})
    lines = ["# Beyond goals: value iteration on w (plan) and the switch against the plain SC policy", "",
             f"`python benchmarks/studies/maze_rewards.py --seeds {' '.join(map(str, args.seeds))}`: "
             f"{args.rewards} rewards "
             f"per family and seed, {args.episodes} episodes each from the URLB start; seeds {', '.join(rows)}.", "",
             "| family | sc return | switch return | plan return | plan - sc (95% CI) | switch - sc (95% CI) |",
             "|---|---:|---:|---:|---:|---:|"]
    summary = {}
    for family in FAMILIES:
        scores = {m: np.concatenate([rows[s][family][m] for s in rows]) for m in MODES}
        cells = [f"{scores[m].mean():.1f}" for m in MODES]
        for mode in ("plan", "switch"):
            diff = scores[mode] - scores["sc"]
            low, high = paired_interval(diff)
            cells.append(f"{diff.mean():+.1f} [{low:+.1f}, {high:+.1f}]")
            summary[f"{family}: {mode} - sc"] = {"mean": float(diff.mean()), "ci95": [low, high]}
        lines.append(f"| {family} | " + " | ".join(cells) + " |")
    write_json(json_path, {"episodes": args.episodes, "rewards_per_family": args.rewards, "rows": rows,
                           "summary": summary})
    write_text(args.results.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
