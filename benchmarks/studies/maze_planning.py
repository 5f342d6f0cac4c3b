"""Maze evaluations of the planning agent, shared by ``zero_shot_maze.py`` and ``planner_sweep.py``.

Every agent acts from the standard URLB start; a task is inferred from 10,000 relabelled dataset
transitions, as for the plain SC policy. Besides the named maze tasks: goals drawn uniformly in
the free space (reward samples relabelled with the evaluation goals' reward), and the goal
reacher given the true goal, driven straight to it or through the planner's graph.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from sb3_sc import SCTD3, HierarchicalSC
from sb3_sc.evaluation import evaluate_zero_shot, rollout
from sc_envs import point_mass_maze

ENV = "SC/point_mass_maze-v0"
GOALS = [f"goal_{i:02d}" for i in range(20)]
REACH = list(point_mass_maze.REACH_TARGETS)
BOUND = 0.03  # success radius of the evaluation goals


def goal_state(xy: np.ndarray) -> np.ndarray:
    """The state (x, y, 0, 0): a goal at rest."""
    return np.array([xy[0], xy[1], 0.0, 0.0], np.float32)


def free_goals(n: int, seed: int) -> np.ndarray:
    """(n, 2) goals drawn uniformly in the maze's free space (away from the start: any room)."""
    return point_mass_maze.GEOMETRY.sample_free(np.random.default_rng(10_000 + seed), n)


def reaches(goal_xy: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Physics states -> whether each is within the success bound of ``goal_xy``."""
    return lambda physics: np.linalg.norm(np.asarray(physics)[:, :2] - goal_xy, axis=1) <= BOUND


def success_on_free_goals(agent: HierarchicalSC, goals_xy: np.ndarray, episodes: int, seed: int,
                          n_reward_samples: int = 10_000) -> list[float]:
    """Per goal, the share of episodes that reach it, the task inferred from relabelled reward samples."""
    data = agent.model.dataset
    idx = np.random.default_rng(seed).choice(len(data), size=min(n_reward_samples, len(data)), replace=False)
    xy = data.physics[idx, :2]
    out = []
    for goal in goals_xy:
        agent.set_reward(data.next_observations[idx], point_mass_maze.goal_reward(xy, tuple(goal)))
        episodes_run = rollout([gym.make(ENV) for _ in range(episodes)],
                               lambda obs, start: agent.predict(obs, episode_start=start)[0], seed,
                               [reaches(goal)] * episodes)
        out.append(float(episodes_run.reached.mean()))
    return out


def success_with_true_goals(sc: SCTD3, agent: HierarchicalSC | None, goals_xy: np.ndarray, episodes: int,
                            seed: int) -> list[float]:
    """The model's own goal reacher handed each goal at rest: straight (``agent`` None) or planned."""
    reacher = sc.policy.goal_reacher
    out = []
    for goal in goals_xy:
        g = goal_state(goal)
        if agent is not None:
            agent.set_goal(g)

        def act(obs: np.ndarray, start: np.ndarray, g: np.ndarray = g) -> np.ndarray:
            if agent is not None:
                return agent.predict(obs, episode_start=start)[0]
            return drive(sc, reacher, obs, g)

        episodes_run = rollout([gym.make(ENV) for _ in range(episodes)], act, seed, [reaches(goal)] * episodes)
        out.append(float(episodes_run.reached.mean()))
    return out


def drive(sc: SCTD3, reacher: Any, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The goal reacher's deterministic action pi(s; g) for each row of ``obs``."""
    sg = sc._to_tensor(np.concatenate([obs, np.broadcast_to(goal, obs.shape)], -1))
    with torch.no_grad():
        return sc.policy.unscale_action(reacher.actor(sg).cpu().numpy())


def named_tasks(agent: HierarchicalSC, episodes: int, seed: int) -> dict[str, float]:
    """Goal success over the 20 evaluation goals and the mean return of the 4 reach tasks."""
    results = evaluate_zero_shot(agent, ENV, GOALS + REACH, n_episodes=episodes, seed=seed)
    return {"goal_success": float(np.mean([results[g]["success"] for g in GOALS])),
            "reach_return": float(np.mean([results[t]["return"] for t in REACH])),
            "per_goal": {g: results[g]["success"] for g in GOALS},
            "reach_returns": {t: results[t]["return"] for t in REACH}}


def acting_speed(agent: HierarchicalSC, seconds: float = 3.0) -> float:
    """Planning-agent steps per second for one env (planning and acting included, the env's step not):
    ``predict`` on observations recorded from one plan-mode episode of a goal in the far room."""
    data = agent.model.dataset
    agent.set_reward(data.next_observations[:10_000], data.relabel("goal_15")[:10_000])
    recorded = rollout([gym.make(ENV)], lambda obs, start: agent.predict(obs, episode_start=start)[0], 0,
                       keep_observations=True).observations[0]
    agent.reset()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        agent.predict(recorded[n % len(recorded)])
        n += 1
    return n / (time.perf_counter() - start)
