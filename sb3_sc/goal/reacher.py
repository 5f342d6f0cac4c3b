"""The goal reacher: goal-conditioned TD3 whose value counts the steps between states (Section 4.2)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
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
from sb3_sc.common.targets import n_step_return

OFFLINE_GOAL_MIX = (0.2, 0.5, 0.3)  # learns longer distances than the paper's (s', future states, random states)
ONLINE_GOAL_MIX = (0.5, 0.0, 0.5)  # the paper's: online batches carry no future states


def default_goal_mix(offline: bool) -> tuple[float, float, float]:
    """The hindsight mix a model uses when none is given: with future states offline, the paper's online."""
    return OFFLINE_GOAL_MIX if offline else ONLINE_GOAL_MIX


def check_goal_mix(goal_mix: Sequence[float]) -> None:
    """:raises ValueError: unless ``goal_mix`` is 3 non-negative fractions summing to 1"""
    if len(goal_mix) != 3 or min(goal_mix) < 0 or not math.isclose(sum(goal_mix), 1.0):
        raise ValueError(f"goal_mix must be 3 non-negative fractions summing to 1, got {goal_mix}")


class GoalReacher(nn.Module):
    """Q(s, a; g) with reward -1 per step, done when s' == g, and its actor pi(s; g) (Listing 4).

    :param goal_mix: fractions of goals that are (s', a geometric future state of s', a random
        batch state). The paper's HER mix is (0.5, 0, 0.5); (0.2, 0.5, 0.3) learns longer distances.
    :param max_steps: distances are capped at this many steps (Q at or below -(1 - gamma^max_steps)/(1 - gamma))
    :param n_step: TD targets over up to this many dataset steps (1: the paper's one-step target).
        Distances propagate n times faster per update, so the horizon covers a whole maze sooner; the
        price is that the n - 1 later steps follow the dataset's actions (distances biased upwards by
        at most the detour those actions make, a few steps for small n).
    :param actor_arch: hidden widths of the actor's head (None: one layer of ``hidden_dim``)
    :param critic_arch: hidden widths of the critic's heads (None: one layer of ``hidden_dim``)
    :param optimizer: makes each network's optimiser from (parameters, learning rate)
    """

    def __init__(self, obs_dim: int, action_dim: int, hidden_dim: int = 256, branch_dim: int = 128,
                 gamma: float = 0.99, learning_rate: float = 1e-4, tau: float = 0.01, target_policy_noise: float = 0.2,
                 target_noise_clip: float = 0.3, goal_mix: tuple[float, float, float] = (0.2, 0.5, 0.3),
                 max_steps: int = 1000, n_step: int = 1, actor_arch: Sequence[int] | None = None,
                 critic_arch: Sequence[int] | None = None, optimizer: OptimizerFactory = adam) -> None:
        super().__init__()
        check_goal_mix(goal_mix)
        if n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {n_step}")
        self.gamma, self.tau = gamma, tau
        self.target_policy_noise, self.target_noise_clip = target_policy_noise, target_noise_clip
        self.goal_mix, self.max_steps, self.n_step = tuple(goal_mix), max_steps, n_step
        self.smoothing = (target_policy_noise, target_noise_clip)  # TD3's target smoothing (sigma, clip)
        self.q_init = -1.0 / (1.0 - gamma)  # pessimistic initialisation (Appendix C.1)
        self.critic, self.critic_target, self.actor = td3_networks(  # Q(s, a; g): one output, conditioned on g
            obs_dim=obs_dim, cond_dim=obs_dim, action_dim=action_dim, out_dim=1, hidden_dim=hidden_dim,
            branch_dim=branch_dim, learning_rate=learning_rate, actor_arch=actor_arch, critic_arch=critic_arch,
            optimizer=optimizer)

    def optimizers(self) -> list[torch.optim.Optimizer]:
        """The actor's and the critic's optimisers."""
        return [self.actor.optimizer, self.critic.optimizer]

    def q_values(self, critic: nn.Module, obs: torch.Tensor, goals: torch.Tensor,
                 actions: torch.Tensor) -> torch.Tensor:
        """Twin Q(s, a; g) of shape (2, B), offset so that a fresh network predicts -1/(1 - gamma).

        In fp32 even under bf16 autocast: bf16 cannot resolve Q near -1/(1 - gamma) (steps 0.5 apart
        at -100), where the step count of :meth:`steps_from_q` is most sensitive.
        """
        return critic(torch.cat([obs, goals], -1), actions)[..., 0].float() + self.q_init

    def sample_goals(self, batch: TransitionBatch) -> torch.Tensor:
        """Hindsight goals: the first rows get s', then future states, then random batch states."""
        n = len(batch.observations)
        n_next = round(self.goal_mix[0] * n)
        n_future = round(self.goal_mix[1] * n)
        random = batch.next_observations[torch.randperm(n, device=batch.observations.device)]
        return torch.cat([batch.next_observations[:n_next], batch.future_observations[n_next:n_next + n_future],
                          random[n_next + n_future:]])

    @torch.no_grad()
    def td_target(self, batch: TransitionBatch, goals: torch.Tensor) -> torch.Tensor:
        """-(1 - gamma^m)/(1 - gamma) + gamma^m Q'(s_{t+m}, pi(s_{t+m}; g); g), the bootstrap dropped
        where s_{t+m} == g or is terminal; m <= n_step stops early at the goal, a terminal or the episode's end.
        With ``n_step`` 1 this is the usual -1 + gamma Q'(s', pi(s'; g); g)."""
        later, discounts, valid = batch.window(self.n_step)
        reached = (later == goals).all(-1) & valid  # (n, B): arriving at the goal ends it like a terminal
        rewards = torch.full_like(discounts, -1.0).unsqueeze(-1)
        summed, boot_obs, boot = n_step_return(rewards, later, discounts * (~reached).to(discounts.dtype), valid,
                                               self.gamma)
        next_actions = smoothed_action(self.actor(torch.cat([boot_obs, goals], -1)), self.target_policy_noise,
                                       self.target_noise_clip)
        next_q = self.q_values(self.critic_target, boot_obs, goals, next_actions).min(0).values
        return summed.squeeze(-1) + boot * next_q

    def train_step(self, batch: TransitionBatch, update_actor: bool = True) -> dict[str, torch.Tensor]:
        """One TD3 step (SB3's ``TD3.train`` order): the critic, then, with ``update_actor`` (TD3's delayed
        step), the actor and the targets; returns the losses as detached scalar tensors."""
        obs = batch.observations
        goals = self.sample_goals(batch)
        # Critic: both twins regress on the (n-step) target of reward -1 per step until the goal
        target = self.td_target(batch, goals)
        q = self.q_values(self.critic, obs, goals, batch.actions)
        critic_loss = F.mse_loss(q, target.expand_as(q), reduction="none").mean(1).sum()
        optimize(critic_loss, self.critic.optimizer)
        logs = {"goal_q_loss": critic_loss.detach(), "goal_q": q.detach().mean()}
        if update_actor:
            # Actor: ascend the lower twin's Q at the smoothed action, then the critic's target follows (Polyak)
            _, q_pi = policy_q(self.actor, self.critic, torch.cat([obs, goals], -1),
                               lambda actions: self.q_values(self.critic, obs, goals, actions), self.smoothing)
            actor_loss = -q_pi.min(0).values.mean()
            optimize(actor_loss, self.actor.optimizer)
            soft_update(self.critic, self.critic_target, self.tau)
            logs["goal_actor_loss"] = actor_loss.detach()
        return logs

    def steps_from_q(self, q: torch.Tensor) -> torch.Tensor:
        """Step count k from Q = -(1 - gamma^k)/(1 - gamma): k = log(1 + (1 - gamma) Q) / log(gamma).

        Discounted values saturate for far pairs; step counts do not (capped at ``max_steps``).
        """
        floor = self.gamma**self.max_steps
        return torch.log((1.0 + (1.0 - self.gamma) * q).clamp(floor, 1.0)) / math.log(self.gamma)

    @torch.no_grad()
    def one_way_steps(self, obs: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """max_a Q(s, a; g) as a step count, with a = pi(s; g) (deterministic)."""
        sg = torch.cat([obs, goals], -1)
        return self.steps_from_q(self.q_values(self.critic, obs, goals, self.actor(sg)).min(0).values)

    @torch.no_grad()
    def distance(self, obs: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """Symmetric minimal-path distance of Eq. (5) in steps: mean of the two one-way step counts
        (both directions in one batched forward pass)."""
        steps = self.one_way_steps(torch.cat([obs, goals]), torch.cat([goals, obs]))
        return 0.5 * (steps[: len(obs)] + steps[len(obs):])
