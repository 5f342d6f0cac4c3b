"""The planning agent on the maze: clusters, waypoints and trajectories, one panel per mode."""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np

from sb3_sc.common.datasets import reward_samples
from sb3_sc.evaluation import rollout
from sb3_sc.viz.figures import pyplot, save_png
from sb3_sc.viz.plane import Plane

if TYPE_CHECKING:
    from sb3_sc.planning import HierarchicalSC, Plan
    from sb3_sc.sctd3 import SCTD3


def plot_plan_modes(agent: HierarchicalSC, env_id: str, task: str, path: str | os.PathLike,
                    modes: tuple[str, ...] = ("sc", "switch", "plan"), seed: int = 0) -> Path:
    """One episode of ``task`` per mode of the planning ``agent`` (a
    :class:`~sb3_sc.planning.HierarchicalSC`), drawn by :func:`plot_plans` with the best-rewarded
    sample as the goal; the task is inferred from 10,000 relabelled samples of the model's dataset."""
    model = agent.model
    samples = reward_samples(model.dataset, task, seed=seed)
    runs = {}
    for mode in modes:
        acting = copy.copy(agent)
        acting.mode = mode
        acting.set_reward(*samples)
        plans: list[Plan | None] = []

        def act(obs: np.ndarray, start: np.ndarray, acting: HierarchicalSC = acting,
                plans: list[Plan | None] = plans) -> np.ndarray:
            action = acting.predict(obs, episode_start=start)[0]
            plans.append(acting.plan)
            return action

        episode = rollout([gym.make(env_id, task=task)], act, seed, keep_observations=True)
        start_plan = plans[0]
        assert start_plan is not None  # every predict() sets the plan
        runs[mode] = {"trajectory": episode.observations[0], "waypoints": start_plan.waypoints}
    best = samples[0][int(np.argmax(samples[1]))]  # the best-rewarded sample: the goal, for a goal task
    return plot_plans(model, runs, path, goal=(float(best[0]), float(best[1])))


def plot_plans(model: SCTD3, runs: dict[str, dict[str, np.ndarray]], path: str | os.PathLike,
               goal: tuple[float, float] | None = None, resolution: int = 60) -> Path:
    """One panel per mode over the maze's free space: the model's clusters (states at rest), the
    trajectory, the waypoints of the plan at the start (if any) and the goal.

    :param model: the trained SCTD3 the agents use (maze domain, clustered)
    :param runs: mode -> ``{"trajectory": (T + 1, obs_dim), "waypoints": (k, obs_dim)}``
    :param goal: xy of the goal, drawn as a star
    """
    plt = pyplot()
    plane = Plane.of(model, resolution=resolution)
    if not plane.maze:
        raise ValueError(f"plot_plans needs a model trained on a maze dataset, got domain {plane.domain!r}")
    clusters = model.cluster(plane.states) % 20
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 4.2), squeeze=False)
    for ax, (mode, run) in zip(axes[0], runs.items()):
        plane.draw(ax, clusters, cmap="tab20", alpha=0.45)
        trajectory = run["trajectory"]
        ax.plot(trajectory[:, 0], trajectory[:, 1], color="black", lw=1.2, label="trajectory")
        ax.plot(*trajectory[0, :2], "o", color="black", ms=5)
        waypoints = run.get("waypoints")
        if waypoints is not None and len(waypoints):
            ax.plot(waypoints[:, 0], waypoints[:, 1], ".-", color="tab:red", ms=5, lw=0.8, label="plan at start")
        if goal is not None:
            ax.plot(*goal, "*", color="gold", mec="black", ms=14, label="goal")
        ax.set_title(mode, fontsize=10)
    axes[0][0].legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    return save_png(fig, path, dpi=110)
