"""A straightforward SCTD3 gradient step, written the way research code usually is, to time the library against.

Same networks, sizes and losses as :class:`sb3_sc.SCTD3` (goal reacher, Eq. 9 encoder, online
K-Means, USFA and actor; tasks mixed more simply), but: each twin head is its own module called
separately, numpy batches are
turned into tensors every step, the K-Means update loops over clusters in Python (the paper's
Listing 1), the two directions of the Eq. (5) distance are separate passes, actor losses
backpropagate into the critics (and the gradients are thrown away), per-tensor Adam and Polyak
loops. Used by ``benchmarks/speed/update_speed.py``; not part of the library.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.networks import feature_mlp, orthogonal_init, preprocessor


class Critic(nn.Module):
    """``[pre([s, a]), pre([s, c])]`` then two twin heads Lin, ReLU, Lin: a list of two outputs."""

    def __init__(self, obs_dim: int, cond_dim: int, act_dim: int, out_dim: int, hidden: int, feature: int) -> None:
        super().__init__()
        self.obs_dim = obs_dim
        self.pre_sa = preprocessor(obs_dim + act_dim, hidden, feature)
        self.pre_sc = preprocessor(obs_dim + cond_dim, hidden, feature)
        self.heads = nn.ModuleList(nn.Sequential(nn.Linear(2 * feature, hidden), nn.ReLU(),
                                                 nn.Linear(hidden, out_dim)) for _ in range(2))
        self.apply(orthogonal_init)

    def forward(self, sc: torch.Tensor, a: torch.Tensor) -> list[torch.Tensor]:
        s = sc[:, : self.obs_dim]
        h = torch.cat([self.pre_sa(torch.cat([s, a], -1)), self.pre_sc(sc)], -1)
        return [head(h) for head in self.heads]


class Actor(nn.Module):
    def __init__(self, obs_dim: int, cond_dim: int, act_dim: int, hidden: int, feature: int) -> None:
        super().__init__()
        self.obs_dim = obs_dim
        self.pre_s = preprocessor(obs_dim, hidden, feature)
        self.pre_sc = preprocessor(obs_dim + cond_dim, hidden, feature)
        self.head = nn.Sequential(nn.Linear(2 * feature, hidden), nn.ReLU(), nn.Linear(hidden, act_dim))
        self.apply(orthogonal_init)

    def forward(self, sc: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.head(torch.cat([self.pre_s(sc[:, : self.obs_dim]), self.pre_sc(sc)], -1)))


def noisy(mu: torch.Tensor, sigma: float = 0.2, clip: float = 0.3) -> torch.Tensor:
    return (mu + (torch.randn_like(mu) * sigma).clamp(-clip, clip)).clamp(-1, 1)


def polyak(net: nn.Module, target: nn.Module, tau: float) -> None:
    for p, tp in zip(net.parameters(), target.parameters(), strict=True):
        tp.data.copy_(tau * p.data + (1 - tau) * tp.data)


class TwinTD3:
    """A twin-head critic, its target, an actor and per-tensor Adam optimisers."""

    def __init__(self, obs_dim: int, cond_dim: int, act_dim: int, out_dim: int, hidden: int, feature: int,
                 lr: float) -> None:
        self.critic = Critic(obs_dim, cond_dim, act_dim, out_dim, hidden, feature)
        self.target = copy.deepcopy(self.critic)
        self.actor = Actor(obs_dim, cond_dim, act_dim, hidden, feature)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=lr, foreach=False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=lr, foreach=False)

    def critic_update(self, loss: torch.Tensor) -> None:
        self.critic_opt.zero_grad()
        loss.backward()
        self.critic_opt.step()

    def actor_update(self, loss: torch.Tensor, tau: float) -> None:
        self.actor_opt.zero_grad()
        loss.backward()
        self.actor_opt.step()
        polyak(self.critic, self.target, tau)


class ReferenceSCTD3:
    """One full SCTD3 step (Algorithm 1, lines 4-7) in the straightforward style."""

    def __init__(self, data: OfflineDataset, n_clusters: int, latent_dim: int, hidden: int, feature: int,
                 encoder_hidden: int, lr: float, batch_size: int, gamma: float = 0.99, seed: int = 0) -> None:
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.data, self.batch_size, self.gamma, self.k = data, batch_size, gamma, n_clusters
        obs_dim, act_dim = data.observations.shape[1], data.actions.shape[1]
        self.goal = TwinTD3(obs_dim, obs_dim, act_dim, 1, hidden, feature, lr)
        self.usfa = TwinTD3(obs_dim, n_clusters, act_dim, n_clusters, hidden, feature, lr)
        self.encoder = feature_mlp(obs_dim, encoder_hidden, latent_dim)
        self.encoder_opt = torch.optim.Adam(self.encoder.parameters(), lr=5 * lr, foreach=False)
        self.centers = self.encoder(torch.as_tensor(data.observations[:n_clusters])).detach()

    def batch(self) -> tuple[torch.Tensor, ...]:
        idx = self.rng.integers(len(self.data.observations), size=self.batch_size)
        return tuple(torch.as_tensor(x[idx]) for x in (self.data.observations, self.data.actions,
                                                        self.data.next_observations, self.data.discounts))

    def goal_q(self, critic: nn.Module, s: torch.Tensor, g: torch.Tensor, a: torch.Tensor) -> list[torch.Tensor]:
        return [q[:, 0] - 1 / (1 - self.gamma) for q in critic(torch.cat([s, g], -1), a)]

    def steps(self, s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        q = torch.min(*self.goal_q(self.goal.critic, s, g, self.goal.actor(torch.cat([s, g], -1))))
        return torch.log((1 + (1 - self.gamma) * q).clamp(self.gamma**1000, 1)) / math.log(self.gamma)

    def step(self) -> None:
        s, a, s2, disc = self.batch()
        n = len(s)
        # goal reacher: HER goals (half s', half random), reward -1, done when s' == g
        g = torch.cat([s2[: n // 2], s2[torch.randperm(n)][n // 2:]])
        with torch.no_grad():
            a2 = noisy(self.goal.actor(torch.cat([s2, g], -1)))
            next_q = torch.min(*self.goal_q(self.goal.target, s2, g, a2))
            target = -1 + self.gamma * disc * (~(s2 == g).all(-1)).float() * next_q
        loss = sum(F.mse_loss(q, target) for q in self.goal_q(self.goal.critic, s, g, a))
        self.goal.critic_update(loss)
        pi = noisy(self.goal.actor(torch.cat([s, g], -1)))
        self.goal.actor_update(-torch.min(*self.goal_q(self.goal.critic, s, g, pi)).mean(), 0.01)
        # encoder, Eq. (9): both directions of Eq. (5) as separate passes
        goals = s2[torch.randperm(n)]
        with torch.no_grad():
            d = 0.5 * (self.steps(s, goals) + self.steps(goals, s))
        latent_loss = (torch.linalg.vector_norm(self.encoder(s) - self.encoder(goals), dim=-1) - d).pow(2).mean()
        self.encoder_opt.zero_grad()
        latent_loss.backward()
        self.encoder_opt.step()
        # online K-Means, Listing 1: one cluster at a time
        with torch.no_grad():
            z = self.encoder(s)
            assign = torch.cdist(z, self.centers).argmin(-1)
            for i in range(self.k):
                members = z[assign == i]
                if len(members):
                    self.centers[i] = 0.9 * self.centers[i] + 0.1 * members.mean(0)
        # USFA, Eq. (7), with tasks on the sphere (half from random states' features)
        with torch.no_grad():
            phi = F.one_hot(torch.cdist(self.encoder(s2), self.centers).argmin(-1), self.k).float()
            w = torch.randn(n, self.k)
            w[: n // 2] = phi[torch.randperm(n)][: n // 2] + 0.1 * torch.randn(n // 2, self.k)
            w = w - w.mean(-1, keepdim=True)
            w = math.sqrt(self.k) * F.normalize(w, dim=-1)
            sw2 = torch.cat([s2, w], -1)
            a2 = noisy(self.usfa.actor(sw2))
            psi2 = [torch.softmax(out, -1) / (1 - self.gamma) for out in self.usfa.target(sw2, a2)]
            pick = ((psi2[0] * w).sum(-1) < (psi2[1] * w).sum(-1)).unsqueeze(-1)
            target = phi + self.gamma * disc.unsqueeze(-1) * torch.where(pick, psi2[0], psi2[1])
        sw = torch.cat([s, w], -1)
        psi_loss = sum((torch.softmax(out, -1) / (1 - self.gamma) - target).pow(2).mean()
                       for out in self.usfa.critic(sw, a))
        self.usfa.critic_update(psi_loss)
        pi = noisy(self.usfa.actor(sw))
        q = [(torch.softmax(out, -1) / (1 - self.gamma) * w).sum(-1) for out in self.usfa.critic(sw, pi)]
        self.usfa.actor_update(-torch.min(q[0], q[1]).mean(), 0.01)
