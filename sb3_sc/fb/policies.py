"""Networks of FBTD3: forward F(s, a, z) (twin heads), backward B(s), their targets and the actor pi(s, z)."""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_sc.common.networks import (
    ConditionedActor,
    ConditionedCritic,
    feature_mlp,
    l2_normalize,
    optimizer_factory,
    orthogonal_init,
    split_net_arch,
)
from sb3_sc.common.policies import ConditionedPolicy


class BackwardRepresentation(nn.Module):
    """B(s): Lin, LayerNorm, Tanh, Lin, ReLU, Lin, then scaled to norm sqrt(d)."""

    optimizer: torch.optim.Optimizer  # set by the policy (the target copy has none)

    def __init__(self, obs_dim: int, z_dim: int, hidden_dim: int) -> None:
        super().__init__()
        self.net = feature_mlp(obs_dim, hidden_dim, z_dim)
        self.net.apply(orthogonal_init)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """B(s), on the sqrt(d) sphere."""
        return l2_normalize(self.net(obs))


class FBTD3Policy(ConditionedPolicy):
    """All networks of FB (Touati et al., 2023). Observations are ``[s, z]`` (the task appended).

    ``critic`` is F: controllable_agent's preprocessed network with two twin heads of output d on
    shared preprocessing branches; M(s, a, s'; z) = F(s, a, z)^T B(s') models the
    successor measure of pi_z relative to the data distribution.

    :param obs_dim: dimension of s (the observation space is ``[s, z]``)
    :param z_dim: d, the dimension of z, F and B
    :param hidden_dim: hidden units of F and the actor (paper: 1024)
    :param branch_dim: units of each preprocessing branch of F and the actor (paper: 512)
    :param backward_hidden_dim: hidden units of B (512, as HILP; controllable_agent's 526 is a typo)
    :param backward_lr_coef: B learns at this multiple of the learning rate (1 in controllable_agent)
    :param net_arch: SB3's: hidden widths of the heads of the actor and of F, one list for both or
        ``dict(pi=[...], qf=[...])`` (default: one layer of ``hidden_dim``)
    :param optimizer_class: SB3's, for F, B and the actor (default Adam, fused)
    :param optimizer_kwargs: SB3's, passed to every optimiser
    """

    def __init__(self, observation_space: gym.spaces.Box, action_space: gym.spaces.Box, lr_schedule: Schedule,
                 obs_dim: int, z_dim: int = 50, hidden_dim: int = 256, branch_dim: int = 128,
                 backward_hidden_dim: int = 256, backward_lr_coef: float = 1.0,
                 net_arch: list[int] | dict[str, list[int]] | None = None,
                 optimizer_class: type[torch.optim.Optimizer] = torch.optim.Adam,
                 optimizer_kwargs: dict[str, Any] | None = None) -> None:
        super().__init__(observation_space, action_space, optimizer_class=optimizer_class,
                         optimizer_kwargs=optimizer_kwargs, squash_output=True)
        if observation_space.shape != (obs_dim + z_dim,):
            raise ValueError(f"policy observation space must be (obs_dim + z_dim,) = ({obs_dim + z_dim},), "
                             f"got {observation_space.shape}")
        self.obs_dim, self.z_dim, self.hidden_dim, self.branch_dim = obs_dim, z_dim, hidden_dim, branch_dim
        self.backward_hidden_dim, self.backward_lr_coef = backward_hidden_dim, backward_lr_coef
        self.net_arch = net_arch
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        lr = lr_schedule(1)
        act_dim = int(self.action_space.shape[0])
        pi_arch, qf_arch = split_net_arch(self.net_arch)
        make_optimizer = optimizer_factory(self.optimizer_class, self.optimizer_kwargs)
        self.critic = ConditionedCritic(self.obs_dim, self.z_dim, act_dim, self.z_dim, self.hidden_dim,
                                        self.branch_dim, net_arch=qf_arch)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.backward_net = BackwardRepresentation(self.obs_dim, self.z_dim, self.backward_hidden_dim)
        self.backward_target = copy.deepcopy(self.backward_net).requires_grad_(False)
        self.actor = ConditionedActor(self.obs_dim, self.z_dim, act_dim, self.hidden_dim, self.branch_dim,
                                      net_arch=pi_arch)
        self.critic.optimizer = make_optimizer(self.critic.parameters(), lr)
        self.backward_net.optimizer = make_optimizer(self.backward_net.parameters(), lr * self.backward_lr_coef)
        self.actor.optimizer = make_optimizer(self.actor.parameters(), lr)

    def optimizers(self) -> list[tuple[torch.optim.Optimizer, float]]:
        """Each optimizer with its learning-rate coefficient (for SB3's learning-rate schedule)."""
        return [(self.actor.optimizer, 1.0), (self.critic.optimizer, 1.0),
                (self.backward_net.optimizer, self.backward_lr_coef)]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {"observation_space": self.observation_space, "action_space": self.action_space,
                "obs_dim": self.obs_dim, "z_dim": self.z_dim, "hidden_dim": self.hidden_dim,
                "branch_dim": self.branch_dim, "backward_hidden_dim": self.backward_hidden_dim,
                "backward_lr_coef": self.backward_lr_coef, "net_arch": self.net_arch,
                "optimizer_class": self.optimizer_class, "optimizer_kwargs": self.optimizer_kwargs,
                "lr_schedule": self._dummy_schedule}
