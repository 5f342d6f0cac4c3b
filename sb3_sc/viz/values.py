"""Figure 9, left and middle: the goal reacher's values Q(.; g) beside the latent distance to g."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.viz.figures import DPI, Figure, panels, pixel_size, save_png
from sb3_sc.viz.plane import Plane

if TYPE_CHECKING:
    from sb3_sc.sctd3 import SCTD3


@dataclass(kw_only=True)
class ValueMap(Figure):
    """What :func:`plot_value_map` drew.

    :param goal: (obs_dim,) the goal g
    :param states: (n, obs_dim) the plane's states
    :param q: (n,) Q(s, pi(s; g); g) of each state, the lower twin (max_a Q of Eq. 5's v)
    :param latent_distance: (n,) ||varphi(s) - varphi(g)||_2
    """

    goal: np.ndarray
    states: np.ndarray
    q: np.ndarray
    latent_distance: np.ndarray


@torch.no_grad()
def goal_values(model: SCTD3, states: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """max_a Q(s, a; g) ~ Q(s, pi(s; g); g) of the goal reacher (lower twin), for every state of ``states``.

    :param model: an SCTD3 with a goal reacher (``features="minpath"``)
    """
    reacher = model.policy.goal_reacher
    if reacher is None:
        raise ValueError("goal values need features='minpath' (a goal reacher)")
    obs = model.as_states(states)
    goals = model.as_states(goal).expand_as(obs)
    actions = reacher.actor(torch.cat([obs, goals], -1))
    return reacher.q_values(reacher.critic, obs, goals, actions).min(0).values.cpu().numpy()


def plot_value_map(model: SCTD3, path: str | os.PathLike, goal: np.ndarray | None = None,
                   dataset: OfflineDataset | None = None, plane: Plane | None = None) -> ValueMap:
    """Figure 9 (left, middle): Q(.; g) over the plane beside the latent distance ||varphi(s) - varphi(g)||,
    the goal g as a red circle. A good latent follows the walls: states behind one are far from g.

    :param model: an SCTD3 with a goal reacher (``features="minpath"``)
    :param goal: (obs_dim,) the goal (default: the plane's :meth:`~Plane.default_goal`)
    :param plane: where to draw (default: ``Plane.of(model, dataset)``)
    """
    plane = plane if plane is not None else Plane.of(model, dataset)
    goal = np.asarray(plane.default_goal() if goal is None else goal, np.float32).reshape(-1)
    q = goal_values(model, plane.states, goal)
    distance = np.linalg.norm(model.latent(plane.states) - model.latent(goal[None]), axis=-1)
    fig, axes = panels(2)
    for ax, values, cmap, title in ((axes[0], q, "viridis", "goal reacher Q(s; g)"),
                                    (axes[1], distance, "magma_r", "latent distance ||varphi(s) - varphi(g)||")):
        fig.colorbar(plane.draw(ax, values, cmap), ax=ax, fraction=0.046)
        plane.mark(ax, goal, model)
        ax.set_title(title, fontsize=8)
    size = pixel_size(fig)
    return ValueMap(path=save_png(fig, path, dpi=DPI, tight=False), size=size,
                    caption="Figure 9 (left, middle): the goal reacher's Q(s; g) for the goal g (red) beside the "
                            "latent distance to g.",
                    goal=goal, states=plane.states, q=q, latent_distance=distance)
