"""The plane that every figure of Section 5.3 draws on, and the zero-shot episodes drawn on it.

On a maze (``sc_envs.geometry(domain)`` is not None) the plane is the position plane: one state at
rest per free grid cell, walls drawn in black, as in Figures 9-13. For the robots (walker, cheetah,
quadruped) it is a 2-D embedding (t-SNE or PCA, scikit-learn) of the latent varphi of dataset
states, as Figure 10 embeds the maze's; other states are placed at their nearest embedded
neighbour in the latent.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

import sc_envs
from sb3_sc.common.datasets import OfflineDataset
from sc_envs.geometry import MazeGeometry

if TYPE_CHECKING:
    from sb3_sc.common.conditioned import TaskConditionedTD3
    from sb3_sc.common.protocols import ZeroShotModel
    from sb3_sc.sctd3 import SCTD3

EMBEDDINGS = ("tsne", "pca")


def embed_2d(points: np.ndarray, method: str = "tsne", seed: int = 0) -> np.ndarray:
    """(n, 2) embedding of ``points`` (n, k) by t-SNE (as Figure 10, initialised by PCA) or PCA.

    :param method: ``"tsne"`` or ``"pca"``
    """
    from sklearn.decomposition import PCA
    from sklearn.manifold import TSNE

    points = np.asarray(points, np.float64)
    if method == "pca":
        return PCA(n_components=2, random_state=seed).fit_transform(points)
    if method == "tsne":
        return TSNE(n_components=2, init="pca", perplexity=min(30.0, (len(points) - 1) / 3),
                    random_state=seed).fit_transform(points)
    raise ValueError(f"Unknown embedding {method!r}: expected one of {EMBEDDINGS}")


def dataset_of(model: ZeroShotModel, dataset: OfflineDataset | None = None) -> OfflineDataset:
    """``dataset``, or the model's own."""
    data = dataset if dataset is not None else getattr(model, "dataset", None)
    if data is None:
        raise ValueError("this figure needs a dataset: pass dataset= (the model has none)")
    return data


def named_domain(domain: str | None, env_id: str | None = None) -> str:
    """``domain``, for the figures that run an sb3-sc env and its named tasks.

    :raises ValueError: data of another env (``env_id``), or ExORL data loaded without its domain
    """
    if domain is not None:
        return domain
    if env_id is not None:
        raise ValueError(f"this figure runs sb3-sc's envs and their named tasks; the data is of {env_id} (its "
                         "episodes and its own reward: sb3-sc evaluate)")
    raise ValueError("the dataset has no domain: load it with OfflineDataset.from_exorl(dir, domain)")


def _centres(edges: np.ndarray) -> np.ndarray:
    return 0.5 * (edges[1:] + edges[:-1])


@dataclass
class Plane:
    """States laid out in 2-D: ``states[i]`` is drawn at ``xy[i]``.

    :param domain: the ``sc_envs`` domain (None: data of another env, drawn on the latent's embedding)
    :param states: (n, obs_dim) the states drawn (maze: free cell centres at rest; robots: dataset states)
    :param physics: (n, state_dim) their physics states, from which any task's reward is computed
    :param xy: (n, 2) where each is drawn
    :param extent: (x_min, x_max, y_min, y_max) of the drawing
    :param geometry: the maze's free space (None for an embedding)
    :param free: maze: (rows, cols) mask of the free cells; ``states`` are its True cells, row by row
    :param latent: embedding: (n, latent_dim) varphi of ``states``, to place other states
    :param embedding: embedding: ``"tsne"`` or ``"pca"``
    :param env_id: the env the data was collected on (as the dataset records it)
    """

    domain: str | None
    states: np.ndarray
    physics: np.ndarray
    xy: np.ndarray
    extent: tuple[float, float, float, float]
    geometry: MazeGeometry | None = None
    free: np.ndarray | None = None
    latent: np.ndarray | None = None
    embedding: str | None = None
    env_id: str | None = None

    @classmethod
    def of(cls, model: SCTD3, dataset: OfflineDataset | None = None, resolution: int = 40, n_points: int = 1000,
           embedding: str = "tsne", seed: int = 0, latent: bool = False) -> Plane:
        """The maze's position plane at ``resolution`` x ``resolution`` cells, or for a robot the
        ``embedding`` of the latent of ``n_points`` random dataset states (next observations).

        :param model: the model whose latent a robot's plane embeds (unused on a maze)
        :param dataset: the data (default: the model's); gives the domain
        :param latent: embed the latent even on a maze
        """
        data = dataset_of(model, dataset)
        domain = data.domain
        geometry = sc_envs.geometry(domain) if domain is not None else None
        if domain is not None and geometry is not None and not latent:
            spec = sc_envs.DOMAINS[domain]
            x_edges, y_edges, free = geometry.grid(resolution)
            gx, gy = np.meshgrid(_centres(x_edges), _centres(y_edges))
            states = np.zeros((int(free.sum()), spec.obs_dim), np.float32)
            states[:, 0], states[:, 1] = gx[free], gy[free]  # position first in a maze's observation
            xy = states[:, :2].astype(np.float64)
            physics = np.zeros((len(xy), spec.state_dim))
            physics[:, :2] = xy  # and in its physics state
            return cls(domain, states, physics, xy, (x_edges[0], x_edges[-1], y_edges[0], y_edges[-1]),
                       geometry, free)
        rng = np.random.default_rng(seed)
        idx = np.sort(rng.choice(len(data), size=min(n_points, len(data)), replace=False))
        states = data.next_observations[idx]
        codes = model.latent(states)
        xy = embed_2d(codes, embedding, seed)
        low, high = xy.min(0), xy.max(0)
        pad = 0.05 * (high - low)
        return cls(domain, states, data.physics[idx], xy,
                   (low[0] - pad[0], high[0] + pad[0], low[1] - pad[1], high[1] + pad[1]),
                   latent=codes, embedding=embedding, env_id=data.env_id)

    @property
    def named_domain(self) -> str:
        """The sb3-sc domain, for the figures that run its env and named tasks (:func:`named_domain`)."""
        return named_domain(self.domain, self.env_id)

    @property
    def maze(self) -> bool:
        """Whether this is a maze's position plane (else an embedding of the latent)."""
        return self.geometry is not None

    def locate(self, observations: np.ndarray, model: SCTD3 | None = None) -> np.ndarray:
        """(m, 2) where ``observations`` (m, obs_dim) are drawn: a maze's position, or on an embedding
        the place of the embedded state nearest in ``model``'s latent."""
        observations = np.asarray(observations, np.float32).reshape(-1, self.states.shape[1])
        if self.latent is None:
            return observations[:, :2].astype(np.float64)
        if model is None:
            raise ValueError("placing states on a latent embedding needs the model")
        latent, points = model.latent(observations).astype(np.float64), self.latent.astype(np.float64)
        gaps = (latent**2).sum(1)[:, None] - 2.0 * latent @ points.T + (points**2).sum(1)[None]  # (m, n) only
        return self.xy[gaps.argmin(1)]

    def nearest(self, point: tuple[float, float]) -> int:
        """Index of the state drawn nearest to ``point`` (drawing coordinates)."""
        return int(np.argmin(((self.xy - np.asarray(point)) ** 2).sum(-1)))

    def default_goal(self) -> np.ndarray:
        """The state drawn nearest the centre of the bottom-right quarter of the plane (on the four-room
        maze: the bottom-right room, far from the URLB start in the top-left one)."""
        x0, x1, y0, y1 = self.extent
        return self.states[self.nearest((x0 + 0.75 * (x1 - x0), y0 + 0.25 * (y1 - y0)))]

    def draw(self, ax: Any, values: np.ndarray, cmap: str = "viridis", **style: Any) -> Any:
        """Colour every state by ``values`` (n,): maze cells (walls in black) or embedded points.

        :param style: passed to ``imshow`` (maze) or ``scatter`` (embedding), e.g. ``vmin``, ``norm``
        :return: the mappable (for a colour bar)
        """
        values = np.asarray(values, np.float64).reshape(-1)
        if self.free is None:
            mappable = ax.scatter(self.xy[:, 0], self.xy[:, 1], c=values, cmap=cmap, s=7, linewidths=0, **style)
        else:
            image = np.full(self.free.shape, np.nan)
            image[self.free] = values
            mappable = ax.imshow(np.ma.masked_invalid(image), origin="lower", extent=self.extent, cmap=cmap,
                                 interpolation="nearest", **style)
            ax.imshow(np.ma.masked_where(self.free, np.ones(self.free.shape)), origin="lower", extent=self.extent,
                      cmap="Greys", vmin=0, vmax=1, interpolation="nearest")
        ax.set_xlim(*self.extent[:2])
        ax.set_ylim(*self.extent[2:])
        ax.set_xticks([])
        ax.set_yticks([])
        return mappable

    @staticmethod
    def draw_path(ax: Any, xy: np.ndarray, width: float = 1.6) -> None:
        """A trajectory placed by :meth:`locate` (T + 1, 2), red at its start turning yellow (as Figures
        11-13), its start dotted."""
        from matplotlib.collections import LineCollection

        segments = np.stack([xy[:-1], xy[1:]], 1)
        line = LineCollection(list(segments), cmap="autumn", linewidths=width)
        line.set_array(np.linspace(0.0, 1.0, len(segments)))
        ax.add_collection(line)
        ax.plot(*xy[0], "o", color="red", mec="black", ms=5)

    def mark(self, ax: Any, state: np.ndarray, model: SCTD3 | None = None, **style: Any) -> None:
        """A marker on ``state`` (default: the red circle of Figure 9's goal)."""
        style = {"marker": "o", "color": "red", "mec": "white", "ms": 9, **style}
        ax.plot(*self.locate(state, model)[0], linestyle="none", **style)


Act = Callable[[np.ndarray, np.ndarray], np.ndarray]


def episode(domain: str, act: Act, seed: int = 0, steps: int | None = None) -> np.ndarray:
    """One episode of ``domain``'s reward-free env from its standard reset (the maze: the URLB start),
    acting by ``act(observations, episode_start)`` (:func:`sb3_sc.evaluation.rollout`).

    :param steps: cut the episode after this many steps (None: the domain's episode length)
    :return: (T + 1, obs_dim) the observations, from the reset one on
    """
    from sb3_sc.evaluation import rollout

    limit: dict[str, Any] = {} if steps is None else {"max_episode_steps": steps}
    return rollout([gym.make(sc_envs.env_id(domain), **limit)], act, seed, keep_observations=True).observations[0]


def start_observation(domain: str, seed: int = 0) -> np.ndarray:
    """(obs_dim,) the observation of the standard reset with ``seed``, where :func:`episode` starts."""
    env = gym.make(sc_envs.env_id(domain))
    try:
        return np.asarray(env.reset(seed=seed)[0], np.float32)
    finally:
        env.close()


def zero_shot_episode(model: TaskConditionedTD3, task_vector: np.ndarray, domain: str, seed: int = 0,
                      steps: int | None = None) -> np.ndarray:
    """The zero-shot policy pi(s; w) for ``task_vector`` w, deterministic, for one :func:`episode`."""
    return episode(domain, lambda obs, start: model.predict(obs, task=task_vector, deterministic=True)[0],
                   seed, steps)
