"""Training curves from SB3's progress.csv."""

from __future__ import annotations

import csv
import os
from pathlib import Path

from sb3_sc.viz.figures import pyplot, save_png

CURVES = ("train/psi_loss", "train/actor_loss", "train/goal_q_loss", "train/latent_loss", "train/goal_q",
          "train/minpath_distance", "train/cluster_empty_fraction", "train/cluster_max_share")


def plot_training_curves(progress_csv: str | os.PathLike, path: str | os.PathLike) -> Path:
    """One panel per logged ``train/`` key (x: gradient steps), written atomically as PNG."""
    plt = pyplot()

    with open(progress_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    keys = [k for k in CURVES if rows and k in rows[0] and any(r[k] for r in rows)]
    cols = 4
    n_rows = max(1, -(-len(keys) // cols))
    fig, axes = plt.subplots(n_rows, cols, figsize=(3.2 * cols, 2.4 * n_rows), squeeze=False)
    for ax, key in zip(axes.flat, keys):
        pts = [(float(r["time/gradient_steps"]), float(r[key])) for r in rows if r.get(key)]
        ax.plot(*zip(*pts), lw=1.2)
        ax.set_title(key.removeprefix("train/"), fontsize=9)
        ax.set_xlabel("gradient steps", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(keys):]:
        ax.axis("off")
    fig.tight_layout()
    return save_png(fig, path, dpi=110)
