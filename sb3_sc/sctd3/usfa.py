"""The USFA: twin successor heads psi(s, a; w) and the actor pi(s; w), trained by TD3 (Section 4.1, Eq. 7)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from sb3_sc.common.networks import (
    OptimizerFactory,
    adam,
    smoothed_action,
    td3_networks,
    td3_update,
)
from sb3_sc.common.sampler import TransitionBatch


class USFA(nn.Module):
    """Universal successor features approximator: psi(s, a; w) of d reward features, and pi(s; w) that
    maximises Q(s, a; w) = psi(s, a; w) . w (Borsa et al., 2019; Algorithm 1, line 7).

    With clustered features (SC), phi(s) is one-hot, so psi counts the discounted time spent in each
    cluster: the head is a softmax scaled to sum 1/(1 - gamma) (Section 4.1). Otherwise (SF) it is linear.

    :param obs_dim: dimension of s (inputs are ``[s, w]``)
    :param task_dim: d, the dimension of w, phi and psi
    :param clustered: SC heads (softmax / (1 - gamma)) instead of linear SF heads
    :param actor_arch: hidden widths of the actor's head (None: one layer of ``hidden_dim``)
    :param critic_arch: hidden widths of the psi heads (None: one layer of ``hidden_dim``)
    :param optimizer: makes each network's optimiser from (parameters, learning rate)
    :param bc_alpha: TD3+BC's alpha for the actor (Fujimoto & Gu, 2021; see
        :func:`~sb3_sc.common.networks.actor_step`), None: plain TD3 as the paper
    """

    def __init__(self, obs_dim: int, task_dim: int, action_dim: int, hidden_dim: int = 256, feature_dim: int = 128,
                 clustered: bool = True, gamma: float = 0.99, learning_rate: float = 1e-4, tau: float = 0.01,
                 target_policy_noise: float = 0.2, target_noise_clip: float = 0.3,
                 actor_arch: Sequence[int] | None = None, critic_arch: Sequence[int] | None = None,
                 optimizer: OptimizerFactory = adam, bc_alpha: float | None = None) -> None:
        super().__init__()
        self.obs_dim, self.clustered, self.gamma, self.tau, self.bc_alpha = obs_dim, clustered, gamma, tau, bc_alpha
        self.target_policy_noise, self.target_noise_clip = target_policy_noise, target_noise_clip
        self.critic, self.critic_target, self.actor = td3_networks(
            obs_dim, task_dim, action_dim, task_dim, hidden_dim, feature_dim, learning_rate, actor_arch, critic_arch,
            optimizer)

    def optimizers(self) -> list[torch.optim.Optimizer]:
        """The actor's and the psi heads' optimisers."""
        return [self.actor.optimizer, self.critic.optimizer]

    def successor(self, obs_task: torch.Tensor, actions: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Twin psi(s, a; w) (2, B, d), of the target heads with ``target``. SC: a softmax rescaled to sum
        1/(1 - gamma) (Section 4.1)."""
        out = (self.critic_target if target else self.critic)(obs_task, actions).float()  # fp32 under autocast
        return torch.softmax(out, -1) / (1.0 - self.gamma) if self.clustered else out

    def q_values(self, obs_task: torch.Tensor, actions: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Twin Q(s, a; w) = psi(s, a; w) . w (2, B), w being the last d columns of ``obs_task``."""
        w = obs_task[..., self.obs_dim:]
        return (self.successor(obs_task, actions, target) * w).sum(-1)

    @torch.no_grad()
    def td_target(self, batch: TransitionBatch, tasks: torch.Tensor, next_features: torch.Tensor) -> torch.Tensor:
        """Eq. (7): phi(s') + gamma psi'(s', a'; w), a' = pi(s'; w) with clipped noise, of the twin whose
        Q' = psi'.w is lower (per sample, not an elementwise min); the bootstrap is dropped after a terminal.

        :param tasks: (B, d) training tasks w
        :param next_features: (B, d) phi(s'), the reward features of the next states (ExORL's relabelling)
        :return: (B, d)
        """
        next_sw = torch.cat([batch.next_observations, tasks], -1)
        next_actions = smoothed_action(self.actor(next_sw), self.target_policy_noise, self.target_noise_clip)
        psi_next = self.successor(next_sw, next_actions, target=True)
        lower = (psi_next * tasks).sum(-1).argmin(0)
        bootstrap = psi_next[lower, torch.arange(len(tasks), device=tasks.device)]
        return next_features + (self.gamma * batch.discounts).unsqueeze(-1) * bootstrap

    def train_step(self, batch: TransitionBatch, tasks: torch.Tensor, next_features: torch.Tensor,
                   update_actor: bool = True) -> dict[str, torch.Tensor]:
        """One TD3 update (:func:`~sb3_sc.common.networks.td3_update`): psi fitted to :meth:`td_target` by
        the squared error summed over twins (mean over samples and features), then, with ``update_actor``,
        the actor step on the lower twin's Q and the target update; returns detached scalar losses."""
        target = self.td_target(batch, tasks, next_features)
        sw = torch.cat([batch.observations, tasks], -1)
        psi_loss = (self.successor(sw, batch.actions) - target).pow(2).mean((1, 2)).sum()
        logs = {"psi_loss": psi_loss.detach()}
        actor = td3_update(self.critic, self.critic_target, psi_loss, self.actor, sw,
                           lambda actions: self.q_values(sw, actions), self.target_policy_noise,
                           self.target_noise_clip, self.tau, update_actor,
                           bc=None if self.bc_alpha is None else (self.bc_alpha, batch.actions))
        if actor is not None:
            logs["actor_loss"], q = actor
            logs["q"] = q.mean()
        return logs
