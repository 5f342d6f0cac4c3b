"""What an SC agent expects to do, in words: the clusters of most predicted discounted time (Eq. 6)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import torch

from sb3_sc.common.protocols import ClusteredModel

if TYPE_CHECKING:
    from sb3_sc.sctd3.policies import SCTD3Policy


class Explainable(ClusteredModel, Protocol):
    """What :func:`explain` reads of a model: a clustered :class:`~sb3_sc.SCTD3`'s zero-shot surface, its
    networks (``policy``) and its discount. (A protocol rather than SCTD3 itself: ``sb3_sc.sctd3.sctd3``
    imports this module, for :meth:`SCTD3.explain <sb3_sc.SCTD3.explain>`.)"""

    @property
    def policy(self) -> SCTD3Policy:
        """The networks: ``encoder`` (varphi) and ``clusterer`` (its centres)."""

    @property
    def gamma(self) -> float:
        """The discount of psi."""

    def as_states(self, x: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Observations as a (n, obs_dim) float tensor on the model's device."""

    def successor_clusters(self, observations: np.ndarray, task: np.ndarray | None = None) -> np.ndarray:
        """psi(s, pi(s; w); w) (n, d)."""


@dataclass(frozen=True)
class ClusterTime:
    """One cluster of an :class:`Explanation`.

    :param cluster: its id
    :param time: psi_c(s, pi(s; w); w), the expected discounted number of steps spent in it
    :param share: ``time`` (1 - gamma), its share of all the discounted time
    :param centre: (obs_dim,) the dataset state nearest the cluster's centre in the latent among the
        cluster's own states (None: no dataset, or none of its states in the data)
    """

    cluster: int
    time: float
    share: float
    centre: np.ndarray | None


@dataclass(frozen=True)
class Explanation:
    """The ``top`` clusters where the agent at ``observation`` expects to spend most discounted time.

    :param observation: (obs_dim,) the state explained
    :param task: (d,) the task w
    :param cluster: the observation's own cluster
    :param horizon: 1 / (1 - gamma), the total discounted time psi shares out
    :param top: the clusters, most time first
    """

    observation: np.ndarray
    task: np.ndarray
    cluster: int
    horizon: float
    top: list[ClusterTime]

    def __str__(self) -> str:
        def state(x: np.ndarray | None) -> str:
            return "-" if x is None else np.array2string(x, precision=3, suppress_small=True, max_line_width=10**6)

        lines = [f"In cluster {self.cluster}; expected discounted time per cluster (of {self.horizon:.1f} steps):",
                 f"{'cluster':>8} {'time':>8} {'share':>6}  centre state"]
        lines += [f"{c.cluster:>8} {c.time:>8.1f} {c.share:>6.1%}  {state(c.centre)}" for c in self.top]
        return "\n".join(lines)


@torch.no_grad()
def cluster_centres(model: Explainable, clusters: np.ndarray, states: np.ndarray) -> list[np.ndarray | None]:
    """Per cluster of ``clusters``, the state of ``states`` nearest its centre in the latent, among those
    of that cluster (None if it has none)."""
    clusterer = model.policy.clusterer
    assert clusterer is not None, "cluster_centres() needs a clustered model"
    latent = model.policy.encoder(model.as_states(states)).float()
    own = clusterer.predict(latent).cpu().numpy()
    gaps = torch.cdist(clusterer.centers.float()[torch.as_tensor(clusters)], latent).cpu().numpy()
    gaps[own[None, :] != np.asarray(clusters)[:, None]] = np.inf
    return [states[int(np.argmin(g))] if np.isfinite(g).any() else None for g in gaps]


def explain(model: Explainable, observation: np.ndarray, task: np.ndarray | None = None, top: int = 5,
            n_states: int = 50_000, seed: int = 0) -> Explanation:
    """The ``top`` clusters of largest psi(s, pi(s; w); w) at ``observation``, their time and centres.

    :param model: a clustered SCTD3
    :param task: w (default: the model's task, as set by ``set_task``)
    :param n_states: dataset states searched for the centres (a random subset of the model's dataset)
    """
    if model.policy.clusterer is None:
        raise ValueError("explain() needs a clustered model (clustering='kmeans' or 'kcenters')")
    observation = np.asarray(observation, np.float32).reshape(-1)
    if observation.shape != (model.obs_dim,):
        raise ValueError(f"explain() takes one observation of shape ({model.obs_dim},), got {observation.shape}")
    psi = model.successor_clusters(observation[None], task=task)[0]
    order = np.argsort(-psi, kind="stable")[: max(1, top)]
    centres: list[np.ndarray | None] = [None] * len(order)
    if model.dataset is not None:
        data = model.dataset
        idx = np.random.default_rng(seed).choice(len(data), size=min(n_states, len(data)), replace=False)
        centres = cluster_centres(model, order, data.next_observations[np.sort(idx)])
    horizon = 1.0 / (1.0 - model.gamma)
    w = np.asarray(task, np.float32) if task is not None else model.task
    assert w is not None  # without a task, successor_clusters() above raised
    return Explanation(observation=observation, task=w, cluster=int(model.cluster(observation[None])[0]),
                       horizon=horizon, top=[ClusterTime(int(c), float(psi[c]), float(psi[c] / horizon), centre)
                                             for c, centre in zip(order, centres)])
