"""Maps of what a model learned: its clusters and its distance from a reference state; the cluster
partition with each cluster's diameter (Figure 9, right)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import sc_envs
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.viz.figures import DPI, Figure, panels, pixel_size, pyplot, save_png
from sb3_sc.viz.plane import Plane

if TYPE_CHECKING:
    from sb3_sc.sctd3 import SCTD3


def plot_maze_model(model: SCTD3, path: str | os.PathLike, reference: tuple[float, float] = (-0.15, 0.15),
                    resolution: int = 60) -> Path:
    """Two panels over the free space (velocity 0): cluster ids, and ``model.distance`` to ``reference``.

    :param model: a trained SCTD3 on a maze domain (clustered and/or minpath)
    """
    plt = pyplot()

    domain = model.dataset.domain if model.dataset is not None else None
    geometry = sc_envs.geometry(domain) if domain else None
    if geometry is None:
        raise ValueError(f"plot_maze_model needs a model trained on a maze dataset, got domain {domain!r}")
    x_edges, y_edges, free = geometry.grid(resolution)
    xc, yc = 0.5 * (x_edges[1:] + x_edges[:-1]), 0.5 * (y_edges[1:] + y_edges[:-1])
    gx, gy = np.meshgrid(xc, yc)
    obs = np.zeros((gx.size, model.obs_dim), np.float32)
    obs[:, 0], obs[:, 1] = gx.ravel(), gy.ravel()
    extent = (x_edges[0], x_edges[-1], y_edges[0], y_edges[-1])
    panels = []
    if model.policy.clusterer is not None:
        panels.append(("clusters", model.cluster(obs).reshape(free.shape), "tab20"))
    if model.policy.goal_reacher is not None:
        ref = np.zeros_like(obs)
        ref[:, :2] = reference
        panels.append((f"distance to {reference} (steps)", model.distance(obs, ref).reshape(free.shape), "magma"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 4), squeeze=False)
    for ax, (title, values, cmap) in zip(axes[0], panels):
        im = ax.imshow(np.ma.masked_where(~free, values), origin="lower", extent=extent, cmap=cmap,
                       interpolation="nearest")
        ax.set_title(title, fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    return save_png(fig, path, dpi=110)


@dataclass(kw_only=True)
class ClusterPartition(Figure):
    """What :func:`plot_cluster_partition` drew.

    :param states: (n, obs_dim) the plane's states
    :param clusters: (n,) the cluster of each
    :param diameters: (d,) per cluster the largest ``model.distance`` (Eq. 5, steps) between two of its
        states of the plane (0 for a single state, NaN for a cluster with none)
    :param geodesic_diameters: mazes: (d,) the same with the true shortest free-space path (maze units)
    """

    states: np.ndarray
    clusters: np.ndarray
    diameters: np.ndarray
    geodesic_diameters: np.ndarray | None


def cluster_diameters(clusters: np.ndarray, distance: Any, n_clusters: int) -> np.ndarray:
    """(n_clusters,) the largest ``distance(i, j)`` over the pairs of indices i < j of one cluster.

    :param clusters: (n,) cluster ids
    :param distance: (pairs i, pairs j) -> (p,) distances of those index pairs, in one batch
    """
    i, j = np.nonzero(np.triu(clusters[:, None] == clusters[None, :], 1))
    diameters = np.full(n_clusters, np.nan)
    diameters[np.unique(clusters)] = 0.0
    if len(i):
        np.fmax.at(diameters, clusters[i], np.asarray(distance(i, j), np.float64))
    return diameters


def plot_cluster_partition(model: SCTD3, path: str | os.PathLike, dataset: OfflineDataset | None = None,
                           plane: Plane | None = None, geodesic_resolution: int = 60) -> ClusterPartition:
    """Figure 9 (right): the partition of the plane into the model's d clusters, each labelled in red
    with its diameter in steps (the model's Eq. 5 distance); on a maze a second panel labels each
    with its geodesic diameter (shortest path around the walls, :meth:`MazeGeometry.geodesic`).

    :param model: a clustered SCTD3 with a goal reacher (``features="minpath"``)
    :param plane: where to draw (default: ``Plane.of(model, dataset)``); the diameters are over its states
    :param geodesic_resolution: grid of the geodesic's shortest paths
    """
    plane = plane if plane is not None else Plane.of(model, dataset)
    states, xy = plane.states, plane.xy
    clusters = model.cluster(states)
    diameters = cluster_diameters(clusters, lambda i, j: model.distance(states[i], states[j]), model.task_dim)
    labels = [("diameter in steps (model distance, Eq. 5)", diameters, "{:.0f}")]
    geodesic = None
    if plane.geometry is not None:
        geometry = plane.geometry
        geodesic = cluster_diameters(clusters, lambda i, j: geometry.geodesic(xy[i], xy[j], geodesic_resolution),
                                     model.task_dim)
        labels.append(("geodesic diameter (maze units)", geodesic, "{:.2f}"))
    fig, axes = panels(len(labels))
    for ax, (title, values, fmt) in zip(axes, labels):
        plane.draw(ax, clusters % 20, "tab20", vmin=0, vmax=19, alpha=0.8)
        for c in np.unique(clusters):
            ax.text(*xy[clusters == c].mean(0), fmt.format(values[c]), color="red", fontsize=5, ha="center",
                    va="center")
        ax.set_title(title, fontsize=8)
    size = pixel_size(fig)
    return ClusterPartition(path=save_png(fig, path, dpi=DPI, tight=False), size=size,
                            caption=f"Figure 9 (right): the {model.task_dim} clusters, each labelled with its "
                                    "diameter" + (" (steps; beside it, the geodesic)" if geodesic is not None
                                                  else " in steps"),
                            states=states, clusters=clusters, diameters=diameters, geodesic_diameters=geodesic)
