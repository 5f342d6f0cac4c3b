"""Figure 11: a reward, its cluster approximation phi.w and the zero-shot trajectory (a); the cluster
occupancy psi the USFA predicts along that trajectory, as an animated GIF and a strip of stills (b)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import sc_envs
from sb3_sc.common.datasets import OfflineDataset, reward_samples
from sb3_sc.common.io import atomic_path
from sb3_sc.viz.figures import DPI, Figure, panels, pixel_size, pyplot, save_png
from sb3_sc.viz.plane import Plane, dataset_of, named_domain, zero_shot_episode

if TYPE_CHECKING:
    from sb3_sc.sctd3 import SCTD3


@dataclass(kw_only=True)
class RewardApproximation(Figure):
    """What :func:`plot_reward_approximation` drew.

    :param task: the domain's task whose reward is approximated
    :param states: (n, obs_dim) the plane's states
    :param reward: (n,) the task's reward of each
    :param w: (d,) the weights of Eq. (10) (reward units, not normalised)
    :param approximation: (n,) phi(s).w
    :param task_vector: (d,) w normalised on the sqrt(d) sphere: the task the policy acts on
    :param trajectory: (T + 1, obs_dim) the zero-shot episode of ``task_vector`` from the standard start
    """

    task: str
    states: np.ndarray
    reward: np.ndarray
    w: np.ndarray
    approximation: np.ndarray
    task_vector: np.ndarray
    trajectory: np.ndarray


@dataclass(kw_only=True)
class OccupancyAnimation(Figure):
    """What :func:`plot_occupancy` drew: ``path`` is the strip of stills, ``gif`` the animation.

    :param gif: the animated GIF, one frame per entry of ``steps``
    :param frame_size: (width, height) of a GIF frame in pixels
    :param trajectory: (T + 1, obs_dim) the episode
    :param task_vector: (d,) its task w
    :param steps: (k,) the steps of ``trajectory`` shown
    :param occupancy: (k, d) psi(s_t, pi(s_t; w); w) at each of them
    :param stills: the steps drawn on the strip (a subset of ``steps``)
    """

    gif: Path
    frame_size: tuple[int, int]
    trajectory: np.ndarray
    task_vector: np.ndarray
    steps: np.ndarray
    occupancy: np.ndarray
    stills: np.ndarray


def plot_reward_approximation(model: SCTD3, task: str, path: str | os.PathLike, dataset: OfflineDataset | None = None,
                              plane: Plane | None = None, episode_steps: int | None = None, seed: int = 0,
                              n_reward_samples: int = 10_000) -> RewardApproximation:
    """Figure 11a: ``task``'s reward over the plane (left) and its approximation phi(s).w (right), w from
    ``n_reward_samples`` relabelled dataset transitions (Eq. 10 for clusters, least squares for SF
    features), with the zero-shot trajectory of the normalised w on top.

    :param task: a task of the dataset's domain (``sc_envs.tasks(domain)``)
    :param episode_steps: cut the episode after this many steps (None: the domain's full episode)
    """
    data = dataset_of(model, dataset)
    plane = plane if plane is not None else Plane.of(model, data)
    samples = reward_samples(data, task, n_reward_samples, seed)
    w = model.infer_task(*samples, normalize=False)
    task_vector = model.infer_task(*samples)
    reward = sc_envs.reward_fn(named_domain(data.domain, data.env_id), task)(plane.physics)
    approximation = model.features(plane.states) @ w
    trajectory = zero_shot_episode(model, task_vector, plane.named_domain, seed, episode_steps)
    fig, axes = panels(2)  # each on its own colour scale: a sparse reward's cluster means are small
    for ax, values in zip(axes, (reward, approximation)):
        fig.colorbar(plane.draw(ax, values, "viridis"), ax=ax, fraction=0.046)
    plane.draw_path(axes[1], plane.locate(trajectory, model))
    axes[0].set_title(f"reward: {task}", fontsize=8)
    axes[1].set_title("approximation phi(s).w and the zero-shot trajectory", fontsize=8)
    size = pixel_size(fig)
    return RewardApproximation(path=save_png(fig, path, dpi=DPI, tight=False), size=size,
                               caption=f"Figure 11a: the reward of {task} (left), its approximation phi.w (right) "
                                       "and the zero-shot trajectory (red to yellow).",
                               task=task, states=plane.states, reward=reward, w=w, approximation=approximation,
                               task_vector=task_vector, trajectory=trajectory)


def plot_occupancy(model: SCTD3, trajectory: np.ndarray, task_vector: np.ndarray, path: str | os.PathLike,
                   gif: str | os.PathLike | None = None, dataset: OfflineDataset | None = None,
                   plane: Plane | None = None, frames: int = 40, stills: int = 5) -> OccupancyAnimation:
    """Figure 11b: at steps along ``trajectory``, the plane coloured by the discounted time the USFA
    predicts in each state's cluster, psi(s_t, pi(s_t; w); w) (Eq. 6), with the path so far.

    :param model: a clustered SCTD3
    :param trajectory: (T + 1, obs_dim) an episode of ``task_vector`` (e.g. :func:`plot_reward_approximation`'s)
    :param path: the PNG strip of ``stills`` frames
    :param gif: the animated GIF (default: ``path`` with suffix .gif), one frame per step shown
    :param frames: how many steps to show, evenly spaced from the start to the end (at most one per step)
    """
    plane = plane if plane is not None else Plane.of(model, dataset)
    trajectory = np.asarray(trajectory, np.float32)
    steps = np.unique(np.linspace(0, len(trajectory) - 1, min(frames, len(trajectory))).round().astype(int))
    occupancy = model.successor_clusters(trajectory[steps], task=task_vector)
    clusters, where = model.cluster(plane.states), plane.locate(trajectory, model)
    vmax = float(occupancy.max())

    def draw(ax: Any, k: int) -> Any:
        mappable = plane.draw(ax, occupancy[k][clusters], "viridis", vmin=0.0, vmax=vmax)
        plane.draw_path(ax, where[: steps[k] + 1])
        ax.plot(*where[steps[k]], "o", color="white", mec="black", ms=7)
        ax.set_title(f"step {steps[k]}: predicted time per cluster", fontsize=8)
        return mappable

    plt = pyplot()
    images = []
    for k in range(len(steps)):
        fig, axes = panels(1)
        draw(axes[0], k)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    gif = Path(gif) if gif is not None else Path(path).with_suffix(".gif")
    _write_gif(gif, images)
    shown = steps[np.unique(np.linspace(0, len(steps) - 1, min(stills, len(steps))).round().astype(int))]
    fig, axes = panels(len(shown))
    for ax, t in zip(axes, shown):
        mappable = draw(ax, int(np.searchsorted(steps, t)))
    fig.colorbar(mappable, ax=axes[-1], fraction=0.046)
    size = pixel_size(fig)
    return OccupancyAnimation(path=save_png(fig, path, dpi=DPI, tight=False), size=size,
                              caption="Figure 11b: the cluster occupancy psi predicted at steps along the zero-shot "
                                      "trajectory (the animation shows every step drawn).",
                              gif=gif, frame_size=(images[0].shape[1], images[0].shape[0]), trajectory=trajectory,
                              task_vector=np.asarray(task_vector), steps=steps, occupancy=occupancy, stills=shown)


def _write_gif(path: Path, images: list[np.ndarray], frame_ms: int = 120) -> None:
    """An animated GIF (looping) of RGB ``images``, written atomically."""
    import imageio.v3 as iio

    with atomic_path(path) as tmp:
        iio.imwrite(tmp, np.stack(images), extension=".gif", duration=frame_ms, loop=0)
