"""The temporal encoder: a latent whose distances are temporal distances learned offline by expectile
regression, with no actor (HILP's phi)."""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from sb3_sc.common.networks import OptimizerFactory, adam, feature_mlp, optimize, orthogonal_init, soft_update
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.features.base import FeatureContext, FeatureLearner, register_feature_learner


@register_feature_learner("temporal")
class TemporalEncoder(FeatureLearner):
    """varphi(s) whose distances are temporal distances learned offline, with no actor (HILP's phi).

    V(s, g) = -||varphi(s) - varphi(g)|| is the value of reaching g with reward -1 per step until
    s = g, discount ``gamma``, learned by expectile regression on the dataset's transitions (IQL's
    in-sample maximisation): with ``expectile`` near 1 the regression approaches the best action
    the data shows, so ||varphi(s) - varphi(g)|| approaches the discounted minimal path
    (1 - gamma^d) / (1 - gamma) of d steps (:meth:`steps` reads it back in steps). Goals are future
    states of the same trajectory, or random dataset states with probability ``random_goal_ratio``.
    Two value networks, each with a Polyak target; the latent is the first.

    :param gamma: discount of the temporal distance (SCTD3 passes the model's unless ``features_kwargs``
        sets it); its horizon 1 / (1 - gamma) must cover the distances to rank. On the four-room maze
        (100-400 steps across rooms) 0.99 saturates and the latent folds (cross-room Spearman rho with
        the geodesic below 0), 0.999 ranks them (0.907 over 3 seeds, ``results/latent_quality/maze_temporal.md``)
    :param expectile: the expectile of the regression, in (0, 1): 0.5 is the data's own (mean) hitting time,
        higher leans to the shortest one (HILP: 0.5 for its features, 0.9 for goal reaching)
    :param random_goal_ratio: fraction of goals drawn among random dataset states (HILP: 0.375)
    :param tau: Polyak rate of the target networks (HILP: 0.005, over 1M steps; the maze measurement
        uses 0.05 for the cpu budget of 12k steps)
    :param goal_dims: the observation coordinates that say where a state is, its goal space (as
        gymnasium-robotics' ``achieved_goal``; the mazes' (x, y): ``[0, 1]``): the latent reads only
        these, so its distance is the time to reach a place whatever the speed, and a goal is reached
        when they match. None: the whole observation (the time to reach a state, speed included).
        Measure before choosing: the place alone ranks PointMaze large's cross-wall pairs better (Spearman
        0.953 against 0.891, seed 0) and the four-room maze's cross-room pairs far worse (0.380 against
        0.907, 3 seeds; ``results/latent_quality/*_temporal_place.md``)
    """

    needs_dataset = True  # its goals are future states of the dataset's trajectories
    measures_steps = True
    goal_dims: torch.Tensor | None

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4,
                 optimizer: OptimizerFactory = adam, gamma: float = 0.99, expectile: float = 0.9,
                 random_goal_ratio: float = 0.375, tau: float = 0.005, goal_dims: Sequence[int] | None = None) -> None:
        super().__init__()
        for name, value in (("gamma", gamma), ("expectile", expectile)):
            if not 0.0 < value < 1.0:
                raise ValueError(f"{name} must be in (0, 1), got {value}")
        if not 0.0 <= random_goal_ratio <= 1.0:
            raise ValueError(f"random_goal_ratio must be in [0, 1], got {random_goal_ratio}")
        if not 0.0 < tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {tau}")
        self.gamma, self.expectile, self.random_goal_ratio, self.tau = gamma, expectile, random_goal_ratio, tau
        dims = list(range(obs_dim)) if goal_dims is None else [int(d) for d in goal_dims]
        if not dims or len(set(dims)) != len(dims) or not all(0 <= d < obs_dim for d in dims):
            raise ValueError(f"goal_dims must be distinct observation coordinates in [0, {obs_dim}), got "
                             f"{list(goal_dims or [])}")
        whole = dims == list(range(obs_dim))  # None: no selection to make
        self.register_buffer("goal_dims", None if whole else torch.tensor(dims, dtype=torch.long),
                             persistent=False)  # rebuilt from the constructor's arguments
        self.nets = nn.ModuleList(feature_mlp(len(dims), hidden_dim, latent_dim) for _ in range(2))
        self.nets.apply(orthogonal_init)
        self.targets = copy.deepcopy(self.nets).requires_grad_(False)
        self._make_optimizer(learning_rate, optimizer)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.nets[0](self.place(obs))

    def place(self, obs: torch.Tensor) -> torch.Tensor:
        """The goal-space coordinates of ``obs`` (``goal_dims``), what the latent reads."""
        return obs if self.goal_dims is None else obs.index_select(-1, self.goal_dims)

    @torch.no_grad()
    def steps(self, obs: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """The latent distance read as steps: d with (1 - gamma^d) / (1 - gamma) = ||varphi(s) - varphi(g)||
        (inf beyond the horizon 1 / (1 - gamma))."""
        latent = self(torch.cat([obs, goals]))
        discounted = torch.linalg.vector_norm(latent[: len(obs)] - latent[len(obs):], dim=-1)
        horizon_share = ((1.0 - self.gamma) * discounted).clamp(max=1.0)  # 1: at or beyond the horizon
        return torch.log1p(-horizon_share) / np.log(self.gamma)

    def _values(self, nets: nn.ModuleList, obs: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """(2, B) V_k(s, g) = -||phi_k(s) - phi_k(g)||, the root kept off 0 for its gradient (as HILP)."""
        values, places = [], self.place(torch.cat([obs, goals]))
        for net in nets:
            latent = net(places)
            squared = (latent[: len(obs)] - latent[len(obs):]).pow(2).sum(-1)
            values.append(-squared.clamp_min(1e-6).sqrt())
        return torch.stack(values)

    def train_step(self, batch: TransitionBatch, context: FeatureContext) -> dict[str, torch.Tensor]:
        obs, next_obs = batch.observations, batch.next_observations
        n = len(obs)
        random_goals = next_obs[torch.randperm(n, device=obs.device)]
        use_random = torch.rand(n, 1, device=obs.device) < self.random_goal_ratio
        goals = torch.where(use_random, random_goals, batch.future_observations)
        with torch.no_grad():
            # at the goal (in goal space): reward 0 and no bootstrap
            not_there = (self.place(obs) - self.place(goals)).norm(dim=-1).gt(1e-6).float()
            next_values = self._values(self.targets, next_obs, goals)
            reward, discount = -not_there, self.gamma * not_there
            advantage = reward + discount * next_values.min(0).values - self._values(self.targets, obs, goals).mean(0)
            targets = reward + discount * next_values
            weight = torch.where(advantage >= 0, self.expectile, 1.0 - self.expectile)
        values = self._values(self.nets, obs, goals)
        loss = (weight * (targets - values).pow(2)).mean(-1).sum()
        optimize(loss, self.optimizer)
        soft_update(self.nets, self.targets, self.tau)
        return {"latent_loss": loss.detach(), "temporal_distance": -values[0].mean().detach()}
