"""The USFA: twin successor heads psi(s, a; w) and the actor pi(s; w), trained by TD3 (Section 4.1, Eq. 7)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from sb3_sc.common.networks import (
    OptimizerFactory,
    adam,
    optimize,
    policy_q,
    smoothed_action,
    soft_update,
    td3_networks,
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
    """

    def __init__(self, obs_dim: int, task_dim: int, action_dim: int, hidden_dim: int = 256, branch_dim: int = 128,
                 clustered: bool = True, gamma: float = 0.99, learning_rate: float = 1e-4, tau: float = 0.01,
                 target_policy_noise: float = 0.2, target_noise_clip: float = 0.3,
                 actor_arch: Sequence[int] | None = None, critic_arch: Sequence[int] | None = None,
                 optimizer: OptimizerFactory = adam) -> None:
        super().__init__()
        self.obs_dim, self.clustered, self.gamma, self.tau = obs_dim, clustered, gamma, tau
        self.target_policy_noise, self.target_noise_clip = target_policy_noise, target_noise_clip
        self.smoothing = (target_policy_noise, target_noise_clip)  # TD3's target smoothing (sigma, clip)
        self.critic, self.critic_target, self.actor = td3_networks(  # psi(s, a; w): d outputs, conditioned on w
            obs_dim=obs_dim, cond_dim=task_dim, action_dim=action_dim, out_dim=task_dim, hidden_dim=hidden_dim,
            branch_dim=branch_dim, learning_rate=learning_rate, actor_arch=actor_arch, critic_arch=critic_arch,
            optimizer=optimizer)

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
        """One TD3 step (SB3's ``TD3.train`` order): psi, then, with ``update_actor`` (TD3's delayed step), the
        actor and the targets; returns the losses as detached scalar tensors.

        :param tasks: (B, d) training tasks w
        :param next_features: (B, d) phi(s'), the reward features of the next states
        """
        sw = torch.cat([batch.observations, tasks], -1)
        psi_loss = self.successor_loss(sw, batch, self.td_target(batch, tasks, next_features))
        optimize(psi_loss, self.critic.optimizer)
        logs = {"psi_loss": psi_loss.detach()}
        if update_actor:
            # Actor: ascend Q = psi . w of the lower twin at the smoothed action; then the targets follow (Polyak)
            mu, q = policy_q(self.actor, self.critic, sw, lambda actions: self.q_values(sw, actions), self.smoothing)
            actor_loss = self.actor_loss(q.min(0).values, mu, batch)
            optimize(actor_loss, self.actor.optimizer)
            soft_update(self.critic, self.critic_target, self.tau)
            logs.update(actor_loss=actor_loss.detach(), q=q.detach().mean())
        return logs

    def successor_loss(self, obs_task: torch.Tensor, batch: TransitionBatch, target: torch.Tensor) -> torch.Tensor:
        """Eq. (7)'s regression: both twins' psi(s, a; w) at the data's actions on ``target`` (B, d) (squared
        error summed over twins, mean over samples and d)."""
        return (self.successor(obs_task, batch.actions) - target).pow(2).mean((1, 2)).sum()

    def actor_loss(self, q: torch.Tensor, actions: torch.Tensor, batch: TransitionBatch) -> torch.Tensor:
        """TD3's actor loss -mean Q(s, pi(s; w); w) of the lower twin ``q`` (B,); ``actions`` are pi(s; w)."""
        return -q.mean()
