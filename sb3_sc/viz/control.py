"""Control through w: one target cluster reached along two routes by editing w (Figure 12), and a task
w found from desired cluster visits by Eq. (11), then followed (Figure 13)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.tasks import normalize_task
from sb3_sc.viz.figures import DPI, Figure, panels, pixel_size, save_png
from sb3_sc.viz.plane import Plane, dataset_of, start_observation, zero_shot_episode

if TYPE_CHECKING:
    from sb3_sc.sctd3 import SCTD3


@dataclass(kw_only=True)
class RouteControl(Figure):
    """What :func:`plot_route_control` drew, per panel (route).

    :param target: the target cluster
    :param penalised: the clusters each task penalises
    :param tasks: (d,) each task w (on the sqrt(d) sphere)
    :param trajectories: (T + 1, obs_dim) each task's zero-shot episode
    :param reached: whether each episode entered the target cluster
    """

    target: int
    penalised: list[np.ndarray]
    tasks: list[np.ndarray]
    trajectories: list[np.ndarray]
    reached: list[bool]


@dataclass(kw_only=True)
class OccupancyMatching(Figure):
    """What :func:`plot_occupancy_matching` drew.

    :param start: (obs_dim,) s0, the standard reset observation
    :param desired: (d,) the desired discounted visits O(s0), scaled to sum 1/(1 - gamma) as psi does
    :param desired_path: (T, obs_dim) the states the visits were counted on (None: visits given directly)
    :param task_vector: (d,) the w of Eq. (11)
    :param predicted: (d,) psi(s0, pi(s0; w); w)
    :param trajectory: (T + 1, obs_dim) the zero-shot episode of w
    :param achieved: (d,) the discounted visits of that episode (:func:`discounted_visits`)
    """

    start: np.ndarray
    desired: np.ndarray
    desired_path: np.ndarray | None
    task_vector: np.ndarray
    predicted: np.ndarray
    trajectory: np.ndarray
    achieved: np.ndarray


def edited_task(n_clusters: int, target: int, penalised: Sequence[int] | np.ndarray,
                penalty: float = 1.0) -> np.ndarray:
    """w = 1 on ``target``, -``penalty`` on ``penalised``, 0 elsewhere, centred and on the sqrt(d) sphere
    (Section 4.3)."""
    raw = torch.zeros(n_clusters)
    raw[torch.as_tensor(np.asarray(penalised, np.int64))] = -penalty
    raw[target] = 1.0
    return normalize_task(raw, center=True).numpy()


def discounted_visits(model: SCTD3, states: np.ndarray) -> np.ndarray:
    """O(s0) of Section 4.4 with the discount psi has: sum_t gamma^t 1_C(s_t), the time after the last
    state spent in its cluster, so that it sums to 1/(1 - gamma) as psi does (Eq. 6).

    :param states: (T, obs_dim) s_0 ... s_{T-1}
    """
    clusters = model.cluster(states)
    discount = model.gamma ** np.arange(len(clusters))
    visits = np.bincount(clusters, weights=discount, minlength=model.task_dim)
    visits[clusters[-1]] += model.gamma ** len(clusters) / (1.0 - model.gamma)
    return visits


def _draw_task(ax: Any, plane: Plane, clusters: np.ndarray, w: np.ndarray) -> Any:
    """The plane coloured by each state's cluster weight w_c (blue positive, red negative)."""
    bound = float(np.abs(w).max()) or 1.0
    return plane.draw(ax, w[clusters], "RdBu", vmin=-bound, vmax=bound)


def plot_route_control(model: SCTD3, path: str | os.PathLike, target: int | None = None,
                       penalised: Sequence[Sequence[int] | None] = ((), None), penalty: float = 1.0,
                       dataset: OfflineDataset | None = None, plane: Plane | None = None,
                       episode_steps: int | None = None, seed: int = 0) -> RouteControl:
    """Figure 12: steering by editing w. Each panel's task values the ``target`` cluster and penalises
    some clusters (:func:`edited_task`); by default the first penalises none and the second the
    clusters the first route went through, so the second reaches the target another way if it can.

    :param model: a clustered SCTD3
    :param target: the target cluster (default: that of the plane's :meth:`~Plane.default_goal`)
    :param penalised: per panel the clusters to penalise; None: those of the previous panel's route,
        but for its start's and the target's
    """
    data = dataset_of(model, dataset)
    plane = plane if plane is not None else Plane.of(model, data)
    target = int(model.cluster(plane.default_goal()[None])[0]) if target is None else int(target)
    avoided: list[np.ndarray] = []
    tasks: list[np.ndarray] = []
    trajectories: list[np.ndarray] = []
    for chosen in penalised:
        if chosen is None:
            if not trajectories:
                raise ValueError("penalised[0] cannot be None: there is no route before it")
            route = model.cluster(trajectories[-1])
            avoided.append(np.setdiff1d(route, [target, route[0]]))
        else:
            avoided.append(np.asarray(chosen, np.int64))
        tasks.append(edited_task(model.task_dim, target, avoided[-1], penalty))
        trajectories.append(zero_shot_episode(model, tasks[-1], plane.named_domain, seed, episode_steps))
    reached = [bool(np.any(model.cluster(t) == target)) for t in trajectories]
    plane_clusters = model.cluster(plane.states)
    fig, axes = panels(len(tasks))
    for k, ax in enumerate(axes):
        mappable = _draw_task(ax, plane, plane_clusters, tasks[k])
        plane.draw_path(ax, plane.locate(trajectories[k], model))
        ax.plot(*plane.xy[plane_clusters == target].mean(0), "*", color="gold", mec="black", ms=13)
        ax.set_title(f"route {k + 1}: {len(avoided[k])} clusters penalised, target "
                     f"{'reached' if reached[k] else 'missed'}", fontsize=8)
    fig.colorbar(mappable, ax=axes[-1], fraction=0.046, label="w")
    size = pixel_size(fig)
    return RouteControl(path=save_png(fig, path, dpi=DPI, tight=False), size=size,
                        caption=f"Figure 12: cluster {target} (star) as the target; the second w also penalises "
                                "the first route's clusters (red), steering the agent another way.",
                        target=target, penalised=avoided, tasks=tasks, trajectories=trajectories, reached=reached)


def plot_occupancy_matching(model: SCTD3, path: str | os.PathLike, desired: np.ndarray | None = None,
                            dataset: OfflineDataset | None = None, plane: Plane | None = None,
                            episode_steps: int | None = None, seed: int = 0, horizon: int = 200) -> OccupancyMatching:
    """Figure 13: desired cluster visits from the start s0 (left), the task w that Eq. (11) finds for them
    (``model.task_from_occupancy``, middle), and psi(s0, pi(s0; w); w) with w's zero-shot trajectory (right).

    :param model: a clustered SCTD3
    :param desired: (d,) desired visits, or (T, obs_dim) states whose :func:`discounted_visits` they are
        (default: the ``horizon`` dataset states from the one nearest s0 on, a recorded path to imitate)
    """
    data = dataset_of(model, dataset)
    plane = plane if plane is not None else Plane.of(model, data)
    start = start_observation(plane.named_domain, seed)
    if desired is None:
        first = int(np.argmin(((data.observations - start) ** 2).sum(-1)))
        same = data.episode_ids[first: first + horizon] == data.episode_ids[first]
        desired = data.observations[first: first + int(same.sum())]
    desired = np.asarray(desired, np.float64)
    desired_path = desired if desired.ndim == 2 else None
    visits = discounted_visits(model, desired) if desired_path is not None else desired
    visits = visits / visits.sum() / (1.0 - model.gamma)
    w = model.task_from_occupancy(start, visits)
    predicted = model.successor_clusters(start[None], task=w)[0]
    trajectory = zero_shot_episode(model, w, plane.named_domain, seed, episode_steps)
    clusters = model.cluster(plane.states)
    fig, axes = panels(3)
    scale = {"vmin": 0.0, "vmax": float(max(visits.max(), predicted.max()))}
    plane.draw(axes[0], visits[clusters], "viridis", **scale)
    if desired_path is not None:
        plane.draw_path(axes[0], plane.locate(desired_path, model))
    fig.colorbar(_draw_task(axes[1], plane, clusters, w), ax=axes[1], fraction=0.046)
    fig.colorbar(plane.draw(axes[2], predicted[clusters], "viridis", **scale), ax=axes[2], fraction=0.046)
    plane.draw_path(axes[2], plane.locate(trajectory, model))
    for ax, title in zip(axes, ("desired visits O(s0)", "w by Eq. (11)", "psi(s0; w) and the trajectory")):
        ax.set_title(title, fontsize=8)
    size = pixel_size(fig)
    return OccupancyMatching(path=save_png(fig, path, dpi=DPI, tight=False), size=size,
                             caption="Figure 13: desired cluster visits (left), the w Eq. (11) finds for them "
                                     "(middle), the visits psi predicts for w and its trajectory (right).",
                             start=start, desired=visits, desired_path=desired_path, task_vector=w,
                             predicted=predicted, trajectory=trajectory, achieved=discounted_visits(model, trajectory))
