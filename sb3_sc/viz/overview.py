"""Every figure of the paper's Section 5.3 for one model, and the page that shows them (``sb3-sc viz``)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import sc_envs
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.viz.clusters import plot_cluster_partition
from sb3_sc.viz.control import plot_occupancy_matching, plot_route_control
from sb3_sc.viz.figures import Figure
from sb3_sc.viz.latents import model_name, plot_latent_embeddings
from sb3_sc.viz.occupancy import plot_occupancy, plot_reward_approximation
from sb3_sc.viz.page import Explorer, write_page
from sb3_sc.viz.plane import Plane, dataset_of
from sb3_sc.viz.values import plot_value_map
from sb3_sc.viz.waypoints import plot_planner

if TYPE_CHECKING:
    from sb3_sc.planning import HierarchicalSC
    from sb3_sc.sctd3 import SCTD3

FIGURES = ("values", "clusters", "latents", "reward", "occupancy", "control", "matching", "planning")


@dataclass
class Report:
    """What :func:`write_report` wrote.

    :param page: the page, ``DIR/index.html``
    :param figures: name (of :data:`FIGURES`) -> the figure's data
    :param explorer: the occupancy explorer's data (None for a model without clusters)
    :param skipped: name -> why that figure was not drawn (the model lacks what it shows)
    """

    page: Path
    figures: dict[str, Figure] = field(default_factory=dict)
    explorer: Explorer | None = None
    skipped: dict[str, str] = field(default_factory=dict)


def _missing(model: SCTD3, plane: Plane) -> dict[str, str]:
    """Figure -> what the model (or the domain) lacks for it."""
    no_clusters, no_reacher = "no clusters (clustering=None)", "no goal reacher (features='laplacian')"
    missing: dict[str, str] = {}
    if model.policy.goal_reacher is None:
        missing.update(values=no_reacher, clusters=no_reacher, planning=no_reacher)
    if model.policy.clusterer is None:
        missing.update({name: no_clusters for name in ("clusters", "occupancy", "control", "matching", "planning")})
    if plane.domain is None:
        source = f"the data is of {plane.env_id}" if plane.env_id else "the dataset names no domain"
        other = f"runs sb3-sc's envs and their named tasks ({source})"
        missing.update({name: other for name in ("reward", "occupancy", "control", "matching", "planning")})
    if not plane.maze:
        missing.setdefault("planning", "the planning agent's figure is drawn on mazes only")
    return missing


def write_report(model: SCTD3, out: str | os.PathLike, dataset: OfflineDataset | None = None,
                 what: Sequence[str] = FIGURES, task: str | None = None, compare: Sequence[SCTD3] = (),
                 agent: HierarchicalSC | None = None, episode_steps: int | None = None, resolution: int = 40,
                 frames: int = 40, n_points: int = 1000, embedding: str = "tsne", seed: int = 0) -> Report:
    """Draw the figures ``what`` of a trained SCTD3 into ``out`` and write ``out/index.html``.

    :param model: a trained SCTD3 (a figure it lacks the parts for is skipped, see :attr:`Report.skipped`)
    :param dataset: its data (default: the model's)
    :param what: names of :data:`FIGURES`; "occupancy" draws along "reward"'s episode, so draws that too
    :param task: the task of Figures 11 and of the planner (default: the domain's last task; on another env's
        data the figures of a task are skipped, see :attr:`Report.skipped`)
    :param compare: more models whose latents Figure 10 embeds beside this one's (e.g. a Laplacian one)
    :param agent: a :class:`~sb3_sc.planning.HierarchicalSC` of ``model`` (default: one is built)
    :param episode_steps: cut zero-shot episodes after this many steps (None: full episodes)
    :param resolution: maze grid cells per side; ``n_points``, ``embedding``: a robot's plane (see :class:`Plane`)
    :param frames: steps shown by the occupancy GIF
    """
    unknown = set(what) - set(FIGURES)
    if unknown:
        raise ValueError(f"Unknown figures {sorted(unknown)}: expected some of {FIGURES}")
    out = Path(out)
    data = dataset_of(model, dataset)
    plane = Plane.of(model, data, resolution, n_points, embedding, seed)
    if task is None and data.domain is not None:
        task = sc_envs.tasks(data.domain)[-1]
    missing = _missing(model, plane)
    report = Report(page=out / "index.html", skipped={name: missing[name] for name in what if name in missing})
    wanted = [name for name in FIGURES if name in what and name not in missing]
    figures = report.figures
    episode: dict[str, Any] = {"episode_steps": episode_steps, "seed": seed}
    if "values" in wanted:
        figures["values"] = plot_value_map(model, out / "value_map.png", plane=plane)
    if "clusters" in wanted:
        figures["clusters"] = plot_cluster_partition(model, out / "clusters.png", plane=plane)
    if "latents" in wanted:
        figures["latents"] = plot_latent_embeddings([model, *compare], out / "latents.png", data, n_points,
                                                    embedding, seed)
    if task is not None and ("reward" in wanted or "occupancy" in wanted):  # another env's data has no task
        reward = plot_reward_approximation(model, task, out / "reward.png", data, plane, **episode)
        figures["reward"] = reward
        if model.policy.clusterer is not None:
            report.explorer = Explorer.of(model, plane, reward.trajectory, reward.task_vector)
        if "occupancy" in wanted:
            figures["occupancy"] = plot_occupancy(model, reward.trajectory, reward.task_vector, out / "occupancy.png",
                                                  plane=plane, frames=frames)
    if "control" in wanted:
        figures["control"] = plot_route_control(model, out / "control.png", dataset=data, plane=plane, **episode)
    if "matching" in wanted:
        figures["matching"] = plot_occupancy_matching(model, out / "matching.png", dataset=data, plane=plane,
                                                      **episode)
    if task is not None and "planning" in wanted:
        from sb3_sc.planning import HierarchicalSC

        agent = agent if agent is not None else HierarchicalSC(model, data, seed=seed)
        figures["planning"] = plot_planner(agent, task, out / "planning.png", **episode)
    where = data.domain or data.env_id or "its dataset"
    summary = (f"{model_name(model)} on {where}: d = {model.task_dim}, gamma = {model.gamma}"
               + (f"; task {task}. Zero-shot episodes start from the standard reset (the maze: the URLB start, "
                  "top-left room)." if task is not None else "."))
    write_page(report.page, list(figures.values()), report.explorer, title=f"Successor Clusters: {where}",
               summary=summary)
    return report
