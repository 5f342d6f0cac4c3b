"""Maps of what a maze model learned: its clusters and its distance from a reference state."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

import sc_envs
from sb3_sc.viz.figures import pyplot, save_png


def plot_maze_model(model: Any, path: str | os.PathLike, reference: tuple[float, float] = (-0.15, 0.15),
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
