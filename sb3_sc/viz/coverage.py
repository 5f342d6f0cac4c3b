"""Coverage heatmap of a maze dataset."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import sc_envs
from sb3_sc.viz.figures import pyplot, save_png

if TYPE_CHECKING:
    from sb3_sc.common.datasets import OfflineDataset


def plot_coverage(dataset: OfflineDataset, path: str | os.PathLike, resolution: int = 50) -> Path:
    """Write a PNG heatmap of visited positions (log counts; walls hatched in grey), atomically.

    :raises ValueError: if the dataset's domain is not a maze
    """
    plt = pyplot()

    geometry = sc_envs.geometry(dataset.domain) if dataset.domain else None
    if geometry is None:
        raise ValueError(f"Coverage heatmaps need a maze dataset, got domain {dataset.domain!r}")
    fraction, counts = geometry.coverage(dataset.physics_rows[:, :2], resolution)
    _, _, free = geometry.grid(resolution)
    b = geometry.bounds
    fig, ax = plt.subplots(figsize=(5, 4.4))
    image = np.ma.masked_where(~free, np.log10(1 + counts))
    im = ax.imshow(image, origin="lower", extent=(b.x_min, b.x_max, b.y_min, b.y_max), cmap="viridis")
    ax.imshow(np.ma.masked_where(free, np.ones_like(counts)), origin="lower", cmap="Greys", vmin=0, vmax=2,
              extent=(b.x_min, b.x_max, b.y_min, b.y_max))
    fig.colorbar(im, ax=ax, label="log10(1 + visits)")
    ax.set_title(f"{dataset.domain}: {len(dataset):,} transitions, {100 * fraction:.1f}% of free area visited",
                 fontsize=9)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    return save_png(fig, path, dpi=120)
