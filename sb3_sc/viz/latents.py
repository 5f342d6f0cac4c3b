"""Figure 10: raw states and each model's latent varphi, embedded in 2-D and coloured by position."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

import sc_envs
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.viz.figures import DPI, Figure, panels, pixel_size, save_png
from sb3_sc.viz.plane import dataset_of, embed_2d

if TYPE_CHECKING:
    from sb3_sc.sctd3 import SCTD3


@dataclass(kw_only=True)
class LatentEmbeddings(Figure):
    """What :func:`plot_latent_embeddings` drew.

    :param states: (n, obs_dim) the dataset states embedded
    :param colours: (n, 3) RGB of each, from its position
    :param embeddings: panel title -> (n, 2): ``"raw states"`` first, then each model's latent
    :param method: ``"tsne"`` or ``"pca"``
    """

    states: np.ndarray
    colours: np.ndarray
    embeddings: dict[str, np.ndarray]
    method: str


def model_name(model: SCTD3) -> str:
    """The paper's name of a model's variant: SC or SF, + Minpath or Laplacian."""
    return f"{'SC' if model.clustering else 'SF'} + {str(model.feature_learner).capitalize()}"


def position_colours(states: np.ndarray, domain: str | None, seed: int = 0) -> np.ndarray:
    """(n, 3) RGB: red grows with x and green with y of the maze position; for a robot (or another env's
    states), with the two principal components of the raw state."""
    maze = domain is not None and sc_envs.geometry(domain) is not None
    position = states[:, :2] if maze else embed_2d(states, "pca", seed)
    low, high = position.min(0), position.max(0)
    unit = (position - low) / np.where(high > low, high - low, 1.0)
    return np.stack([unit[:, 0], unit[:, 1], 1.0 - 0.5 * (unit[:, 0] + unit[:, 1])], 1)


def plot_latent_embeddings(models: SCTD3 | Sequence[SCTD3], path: str | os.PathLike,
                           dataset: OfflineDataset | None = None, n_points: int = 1000, method: str = "tsne",
                           seed: int = 0) -> LatentEmbeddings:
    """Figure 10: ``n_points`` random dataset states embedded in 2-D (t-SNE as the paper, or PCA), first
    as raw states, then in each model's latent varphi (e.g. a Laplacian and a Minpath model), every point
    coloured by its position: a latent that keeps the maze's structure keeps the colours together.

    :param models: one model or several, on the same domain
    :param dataset: the states (default: the first model's dataset)
    """
    models = list(models) if isinstance(models, Sequence) else [models]
    data = dataset_of(models[0], dataset)
    idx = np.sort(np.random.default_rng(seed).choice(len(data), size=min(n_points, len(data)), replace=False))
    states = data.next_observations[idx]
    colours = position_colours(states, data.domain, seed)
    embeddings = {"raw states": embed_2d(states, method, seed)}
    for k, model in enumerate(models):
        name = model_name(model)
        embeddings[name if name not in embeddings else f"{name} ({k + 1})"] = embed_2d(model.latent(states), method,
                                                                                       seed)
    fig, axes = panels(len(embeddings))
    for ax, (title, xy) in zip(axes, embeddings.items()):
        ax.scatter(xy[:, 0], xy[:, 1], c=colours, s=5, linewidths=0)
        ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    size = pixel_size(fig)
    return LatentEmbeddings(path=save_png(fig, path, dpi=DPI, tight=False), size=size,
                            caption=f"Figure 10: {method.upper() if method == 'pca' else 't-SNE'} of "
                                    f"{', '.join(embeddings)}, coloured by position.",
                            states=states, colours=colours, embeddings=embeddings, method=method)
