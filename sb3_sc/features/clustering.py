"""Clusterings of the latent space whose one-hot indicators are the reward features (Section 3.2)."""

from __future__ import annotations

import torch
from torch import nn


class Clustering(nn.Module):
    """Centres (K, n) as a buffer (saved with the model) and nearest-centre assignment."""

    centers: torch.Tensor
    fitted: torch.Tensor

    def __init__(self, n_clusters: int, latent_dim: int) -> None:
        super().__init__()
        self.n_clusters = n_clusters
        self.register_buffer("centers", torch.zeros(n_clusters, latent_dim))
        self.register_buffer("fitted", torch.tensor(False))

    def predict(self, latent: torch.Tensor) -> torch.Tensor:
        """(N,) index of the nearest centre."""
        if not bool(self.fitted):
            raise RuntimeError(f"{type(self).__name__} has no centres yet: train the model first")
        return torch.cdist(latent, self.centers).argmin(-1)

    def one_hot(self, latent: torch.Tensor) -> torch.Tensor:
        """(N, K) cluster-occupancy features phi(s) = [1_{C_1}(s), ..., 1_{C_K}(s)]."""
        return nn.functional.one_hot(self.predict(latent), self.n_clusters).to(latent.dtype)

    def stats(self, latent: torch.Tensor) -> dict[str, torch.Tensor]:
        """Cluster statistics of a batch: fraction of empty clusters and the largest cluster's share."""
        counts = torch.bincount(self.predict(latent), minlength=self.n_clusters)
        return {"cluster_empty_fraction": (counts == 0).float().mean(),
                "cluster_max_share": counts.max().float() / len(latent)}


class OnlineKMeans(Clustering):
    """Non-stationary K-Means (Appendix C.4, Listing 1): centres move by exponential smoothing.

    Each ``partial_fit`` assigns the batch to its nearest centres and moves every non-empty
    cluster's centre towards its batch mean with weight ``alpha``; empty clusters keep their centre.
    The first call sets the centres to distinct random batch points. Vectorised with ``index_add_``.

    :param reseed_after: a cluster empty in this many consecutive batches is moved to a random
        batch point (None: never, as in Listing 1). While the latent space is being learned it
        moves far from where the first centres were drawn, and without reseeding a third of the
        clusters can stay empty for good (measured on the maze: 30% of 50 after 1k steps).
    """

    empty_for: torch.Tensor

    def __init__(self, n_clusters: int, latent_dim: int, alpha: float = 0.1, reseed_after: int | None = 100) -> None:
        super().__init__(n_clusters, latent_dim)
        self.alpha, self.reseed_after = alpha, reseed_after
        self.register_buffer("empty_for", torch.zeros(n_clusters, dtype=torch.long), persistent=False)

    @torch.no_grad()
    def partial_fit(self, latent: torch.Tensor) -> None:
        if not bool(self.fitted):
            if len(latent) < self.n_clusters:
                raise ValueError(f"the first K-Means batch needs >= {self.n_clusters} points, got {len(latent)}")
            self.centers.copy_(latent[torch.randperm(len(latent), device=latent.device)[: self.n_clusters]])
            self.fitted.fill_(True)
            return
        assign = torch.cdist(latent, self.centers).argmin(-1)
        sums = torch.zeros_like(self.centers).index_add_(0, assign, latent)
        counts = torch.bincount(assign, minlength=self.n_clusters).unsqueeze(-1)
        means = sums / counts.clamp_min(1)
        rate = self.alpha * (counts > 0).to(latent.dtype)
        self.centers.lerp_(means, rate)
        if self.reseed_after is not None:
            self.empty_for.add_(1).mul_((counts[:, 0] == 0).long())
            dead = self.empty_for >= self.reseed_after
            if bool(dead.any()):
                picks = torch.randint(len(latent), (int(dead.sum()),), device=latent.device)
                self.centers[dead] = latent[picks]
                self.empty_for[dead] = 0


class KCenters(Clustering):
    """Farthest-first traversal (Gonzalez, 1985): a 2-approximation of the K-Centers objective.

    ``fit`` picks a random first centre, then repeatedly the point farthest from all chosen
    centres. It is refitted on fresh latent samples, and fixed once feature learning ends.
    """

    @torch.no_grad()
    def fit(self, latent: torch.Tensor, generator: torch.Generator | None = None) -> None:
        if len(latent) < self.n_clusters:
            raise ValueError(f"K-Centers needs >= {self.n_clusters} points, got {len(latent)}")
        first = torch.randint(len(latent), (1,), generator=generator, device=latent.device)
        chosen = [int(first)]
        nearest = torch.linalg.vector_norm(latent - latent[first], dim=-1)
        for _ in range(self.n_clusters - 1):  # K sequential picks: the algorithm itself is greedy
            i = int(nearest.argmax())
            chosen.append(i)
            nearest = torch.minimum(nearest, torch.linalg.vector_norm(latent - latent[i], dim=-1))
        self.centers.copy_(latent[chosen])
        self.fitted.fill_(True)
