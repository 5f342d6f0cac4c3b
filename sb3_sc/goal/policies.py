"""Policy of GoalTD3: the goal reacher's networks, observations ``[s, g]``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from stable_baselines3.common.type_aliases import Schedule

from sb3_sc.common.policies import ConditionedPolicy
from sb3_sc.goal.reacher import GoalReacher


class GoalTD3Policy(ConditionedPolicy):
    """Wraps a :class:`GoalReacher`; ``actor`` is pi(s; g) over ``[s, g]``.

    :param goal_kwargs: GoalReacher arguments (gamma, goal_mix, max_steps, tau, ...)
    """

    def __init__(self, observation_space: gym.spaces.Box, action_space: gym.spaces.Box, lr_schedule: Schedule,
                 obs_dim: int, hidden_dim: int = 256, feature_dim: int = 128,
                 goal_kwargs: dict[str, Any] | None = None) -> None:
        super().__init__(observation_space, action_space, squash_output=True)
        if observation_space.shape != (2 * obs_dim,):
            raise ValueError(f"policy observation space must be (2 * obs_dim,) = ({2 * obs_dim},), "
                             f"got {observation_space.shape}")
        self.obs_dim, self.hidden_dim, self.feature_dim = obs_dim, hidden_dim, feature_dim
        self.goal_kwargs = dict(goal_kwargs or {})
        self.goal_reacher = GoalReacher(obs_dim, int(action_space.shape[0]), hidden_dim, feature_dim,
                                        learning_rate=lr_schedule(1), **self.goal_kwargs)
        self.actor = self.goal_reacher.actor

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {"observation_space": self.observation_space, "action_space": self.action_space,
                "obs_dim": self.obs_dim, "hidden_dim": self.hidden_dim, "feature_dim": self.feature_dim,
                "goal_kwargs": self.goal_kwargs, "lr_schedule": self._dummy_schedule}
