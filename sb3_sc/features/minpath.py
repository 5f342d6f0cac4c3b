"""The minpath encoder: a latent whose Euclidean distances match the goal reacher's minimal path (Eq. 9)."""

from __future__ import annotations

import torch

from sb3_sc.common.networks import OptimizerFactory, adam, feature_mlp, optimize, orthogonal_init
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.features.base import FeatureContext, FeatureLearner, register_feature_learner
from sb3_sc.goal.reacher import GoalReacher


@register_feature_learner("minpath")
class MinpathEncoder(FeatureLearner):
    """varphi(s) whose Euclidean distances match the goal reacher's minimal-path distance.

    Loss (Eq. 9): (||varphi(s) - varphi(g)|| - d*(s, g))^2 with g a random batch state and d* the
    symmetric step-count distance of Eq. (5) from the goal reacher.
    """

    needs_goal_reacher = True

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4,
                 optimizer: OptimizerFactory = adam) -> None:
        super().__init__()
        self.net = feature_mlp(obs_dim, hidden_dim, latent_dim)
        self.net.apply(orthogonal_init)
        self._make_optimizer(learning_rate, optimizer)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)

    def target_distance(self, obs: torch.Tensor, goals: torch.Tensor, goal_reacher: GoalReacher) -> torch.Tensor:
        """d*(s, g) of Eq. (9): the goal reacher's symmetric step count (Eq. 5)."""
        return goal_reacher.distance(obs, goals)

    def train_step(self, batch: TransitionBatch, context: FeatureContext) -> dict[str, torch.Tensor]:
        goal_reacher = context.goal_reacher
        assert goal_reacher is not None, "the minpath encoder learns from a goal reacher's distances"
        obs = batch.observations
        goals = batch.next_observations[torch.randperm(len(obs), device=obs.device)]
        target = self.target_distance(obs, goals, goal_reacher)
        latent = self.net(torch.cat([obs, goals]))
        predicted = torch.linalg.vector_norm(latent[: len(obs)] - latent[len(obs):], dim=-1)
        loss = (predicted - target).pow(2).mean()
        optimize(loss, self.optimizer)
        return {"latent_loss": loss.detach(), "minpath_distance": target.mean()}
