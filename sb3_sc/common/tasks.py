"""Task vectors w on the sqrt(d) sphere (Section 4.3): sampling for training, normalisation for inference."""

from __future__ import annotations

import math

import torch


def normalize_task(w: torch.Tensor, center: bool) -> torch.Tensor:
    """Project tasks onto the sqrt(d) sphere; ``center`` first removes the mean over d (Section 4.3).

    With cluster-occupancy features, psi sums to 1/(1 - gamma), so adding a constant to w adds a
    constant to every Q: centring loses nothing, and removes redundant tasks. We divide by the
    norm of the centred vector, so the result lies exactly on the sphere. A constant w (a reward
    that is the same everywhere, for which every policy is optimal) maps to 0, also when rounding
    leaves it a remainder: a vector whose norm is below 1e-5 of the uncentred one's is taken as 0.
    """
    scale = torch.linalg.vector_norm(w, dim=-1, keepdim=True)
    if center:
        w = w - w.mean(-1, keepdim=True)
    norm = torch.linalg.vector_norm(w, dim=-1, keepdim=True)
    zero = norm <= 1e-8 + 1e-5 * scale
    return torch.where(zero, torch.zeros_like(w), math.sqrt(w.shape[-1]) * w / norm.clamp_min(1e-8))


def cluster_mean_task(counts: torch.Tensor, sums: torch.Tensor) -> torch.Tensor:
    """Eq. (10) from per-cluster statistics: w_i = sums_i / counts_i, the mean reward of the samples in cluster i.

    A cluster with no sample gets the mean of the other clusters' means, i.e. 0 after centring: no
    preference either way. With no sample at all, w = 0. Sums of (samples, d) one-hot rows, so the
    statistics of two sample sets add up (online inference updates them one sample at a time).

    :param counts: (d,) number of samples in each cluster
    :param sums: (d,) sum of the rewards of those samples
    """
    means = sums / counts.clamp_min(1)
    seen = counts > 0
    if not bool(seen.any()):
        return torch.zeros_like(means)
    return torch.where(seen, means, means[seen].mean())


def optimistic_cluster_task(counts: torch.Tensor, sums: torch.Tensor, optimism: float) -> torch.Tensor:
    """Eq. (10) with optimism in the face of uncertainty, for online inference from the env's own rewards:
    R-max's optimistic start (Brafman and Tennenholtz, 2002) over clusters, a cluster known once seen.

    A seen cluster is worth its mean reward m_i, scaled to [0, 1] over the seen means ((m_i - min m) / spread,
    spread 1 while they are all equal: the scale keeps the order of rewards too small for
    :func:`normalize_task` to tell from 0, a Gaussian tolerance's far tail). A cluster never seen is worth
    ``1 + optimism``, more than any seen one: the agent goes to look until it has seen every cluster it can
    reach, then acts on the plain means (their w after :func:`normalize_task` is :func:`cluster_mean_task`'s).

    Seen clusters get no count bonus on purpose. MBIE-EB's ``optimism / sqrt(1 + n_i)`` (Strehl and Littman,
    2008) leaves, long after the reward is found, a landscape of bonuses of a tenth of the reward's scale;
    under the discount, a goal 500 steps away is worth gamma^500 = 0.007 of itself at gamma 0.99, so the
    agent parks beside a rarely seen cluster instead (``results/online_inference/``).

    :param counts: (d,) number of samples in each cluster
    :param sums: (d,) sum of the rewards of those samples
    :param optimism: how much a cluster never seen is worth above the best seen mean, as a share of the
        spread; 0: the plain means of :func:`cluster_mean_task` (a cluster never seen neutral), as
        ``infer_task`` gives them
    """
    if optimism == 0:
        return cluster_mean_task(counts, sums)
    seen = counts > 0
    means = sums / counts.clamp_min(1)
    if not bool(seen.any()):
        return torch.full_like(means, float(optimism))
    worst, best = means[seen].min(), means[seen].max()
    spread = torch.where(best > worst, best - worst, torch.ones_like(best))
    return torch.where(seen, (means - worst) / spread, torch.full_like(means, 1.0 + float(optimism)))


def sample_tasks(n: int, features: torch.Tensor, mix_ratio: float, center: bool, whiten: bool = True) -> torch.Tensor:
    """``n`` training tasks: Gaussian directions on the sphere, a ``mix_ratio`` share replaced by
    the tasks that best fit a random dataset state's features, phi(s) Cov(phi)^+ (as controllable_agent's SF).

    :param features: (n, d) features phi of random dataset states (a permuted batch)
    :param whiten: False: the mixed tasks are the features themselves, normalised (FB's B(s))
    """
    d = features.shape[-1]
    features = features.float()
    w = normalize_task(torch.randn(n, d, device=features.device), center)
    if mix_ratio > 0:
        if whiten:
            with torch.autocast(features.device.type, enabled=False):  # pinv needs fp32
                cov_pinv = torch.linalg.pinv(features.T @ features / n)
            features = features @ cov_pinv
        from_states = normalize_task(features, center)
        mixed = torch.rand(n, 1, device=features.device) < mix_ratio
        w = torch.where(mixed, from_states, w)
    return w
