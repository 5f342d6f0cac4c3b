"""The planning agent's waypoints and trajectory beside the plain SC policy's (drawn by
:func:`sb3_sc.viz.planning.plot_plans`)."""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sb3_sc.common.datasets import reward_samples
from sb3_sc.viz.figures import Figure
from sb3_sc.viz.plane import dataset_of, episode, named_domain
from sb3_sc.viz.planning import plot_plans

if TYPE_CHECKING:
    from sb3_sc.planning import HierarchicalSC

MODES = {"SC policy": "sc", "planning agent": "plan"}


@dataclass(kw_only=True)
class PlannerComparison(Figure):
    """What :func:`plot_planner` drew.

    :param task: the task both agents were given
    :param trajectories: panel title -> (T + 1, obs_dim) its episode
    :param waypoints: (k, obs_dim) the planning agent's waypoints at the start
    :param goal: xy of the best-rewarded reward sample (for a goal task, the goal)
    """

    task: str
    trajectories: dict[str, np.ndarray]
    waypoints: np.ndarray
    goal: tuple[float, float]


def plot_planner(agent: HierarchicalSC, task: str, path: str | os.PathLike, episode_steps: int | None = None,
                 seed: int = 0, n_reward_samples: int = 10_000) -> PlannerComparison:
    """The plain SC policy (mode ``"sc"``) beside the planning agent (mode ``"plan"``) of a
    :class:`~sb3_sc.planning.HierarchicalSC` on a maze, both given ``task`` by the same reward samples:
    their trajectories, and the waypoints the planner chose at the start.

    :param agent: a HierarchicalSC (any mode: each panel uses a copy in its own mode)
    :param episode_steps: cut the episodes after this many steps (None: the full episode)
    """
    data = dataset_of(agent.model)
    samples = reward_samples(data, task, n_reward_samples, seed)
    runs: dict[str, dict[str, np.ndarray]] = {}
    for title, mode in MODES.items():
        acting = copy.copy(agent)
        acting.mode = mode
        acting.set_reward(*samples)

        def act(obs: np.ndarray, start: np.ndarray, acting: HierarchicalSC = acting) -> np.ndarray:
            return acting.predict(obs, episode_start=start)[0]

        runs[title] = {"trajectory": episode(named_domain(data.domain, data.env_id), act, seed, episode_steps)}
        if mode == "plan":  # the plan at the start, again (predict is deterministic)
            acting.reset()
            acting.predict(runs[title]["trajectory"][:1], episode_start=np.ones(1, bool))
            plan = acting.plan
            assert plan is not None  # the predict() just above set it
            runs[title]["waypoints"] = plan.waypoints
    best = samples[0][int(np.argmax(samples[1]))]
    goal = (float(best[0]), float(best[1]))
    figure = plot_plans(agent.model, runs, path, goal=goal)
    from PIL import Image  # matplotlib's own dependency

    with Image.open(figure) as image:
        size = image.size
    return PlannerComparison(path=figure, size=size,
                             caption=f"The planning agent's waypoints at the start (red) and its trajectory beside "
                                     f"the plain SC policy's, for {task} (goal: star).",
                             task=task, trajectories={t: r["trajectory"] for t, r in runs.items()},
                             waypoints=runs["planning agent"]["waypoints"], goal=goal)
