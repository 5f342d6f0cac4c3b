"""Policy of GoalTD3: the goal reacher's networks, observations ``[s, g]``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import torch
from stable_baselines3.common.type_aliases import Schedule

from sb3_sc.common.networks import optimizer_factory, split_net_arch
from sb3_sc.common.policies import ConditionedPolicy
from sb3_sc.goal.reacher import GoalReacher


class GoalTD3Policy(ConditionedPolicy):
    """Wraps a :class:`GoalReacher`; ``actor`` is pi(s; g) over ``[s, g]``.

    :param goal_kwargs: GoalReacher arguments (gamma, goal_mix, n_step, tau, ...)
    :param net_arch: SB3's: hidden widths of the actor's and the critic's heads, one list for both or
        ``dict(pi=[...], qf=[...])`` (default: one layer of ``hidden_dim``)
    :param optimizer_class: SB3's (default Adam, fused)
    :param optimizer_kwargs: SB3's, passed to both optimisers
    """

    def __init__(self, observation_space: gym.spaces.Box, action_space: gym.spaces.Box, lr_schedule: Schedule,
                 obs_dim: int, hidden_dim: int = 256, branch_dim: int = 128,
                 goal_kwargs: dict[str, Any] | None = None, net_arch: list[int] | dict[str, list[int]] | None = None,
                 optimizer_class: type[torch.optim.Optimizer] = torch.optim.Adam,
                 optimizer_kwargs: dict[str, Any] | None = None) -> None:
        super().__init__(observation_space, action_space, optimizer_class=optimizer_class,
                         optimizer_kwargs=optimizer_kwargs, squash_output=True)
        if observation_space.shape != (2 * obs_dim,):
            raise ValueError(f"policy observation space must be (2 * obs_dim,) = ({2 * obs_dim},), "
                             f"got {observation_space.shape}")
        self.obs_dim, self.hidden_dim, self.branch_dim = obs_dim, hidden_dim, branch_dim
        self.goal_kwargs = dict(goal_kwargs or {})
        self.net_arch = net_arch
        pi_arch, qf_arch = split_net_arch(net_arch)
        self.goal_reacher = GoalReacher(obs_dim, int(action_space.shape[0]), hidden_dim, branch_dim,
                                        learning_rate=lr_schedule(1), actor_arch=pi_arch, critic_arch=qf_arch,
                                        optimizer=optimizer_factory(optimizer_class, optimizer_kwargs),
                                        **self.goal_kwargs)
        self.actor = self.goal_reacher.actor

    def optimizers(self) -> list[tuple[torch.optim.Optimizer, float]]:
        return [(optimizer, 1.0) for optimizer in self.goal_reacher.optimizers()]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {"observation_space": self.observation_space, "action_space": self.action_space,
                "obs_dim": self.obs_dim, "hidden_dim": self.hidden_dim, "branch_dim": self.branch_dim,
                "goal_kwargs": self.goal_kwargs, "net_arch": self.net_arch, "optimizer_class": self.optimizer_class,
                "optimizer_kwargs": self.optimizer_kwargs, "lr_schedule": self._dummy_schedule}
