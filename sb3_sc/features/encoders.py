"""Latent-space learners: the minpath encoder (Eq. 9), its data-graph variant, an offline
temporal-distance encoder (expectile regression, as HILP) and the Laplacian encoder (Wu et al., 2019)."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from sb3_sc.common.networks import adam, feature_mlp, l2_normalize, orthogonal_init, soft_update
from sb3_sc.common.sampler import TransitionBatch, TransitionSampler
from sb3_sc.goal.reacher import GoalReacher
from sb3_sc.planning.cells import latent_cells


class MinpathEncoder(nn.Module):
    """varphi(s) whose Euclidean distances match the goal reacher's minimal-path distance.

    Loss (Eq. 9): (||varphi(s) - varphi(g)|| - d*(s, g))^2 with g a random batch state and d* the
    symmetric step-count distance of Eq. (5) from the goal reacher.
    """

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4) -> None:
        super().__init__()
        self.net = feature_mlp(obs_dim, hidden_dim, latent_dim)
        self.net.apply(orthogonal_init)
        self.optimizer = adam(self.net.parameters(), learning_rate)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)

    def target_distance(self, obs: torch.Tensor, goals: torch.Tensor, goal_reacher: GoalReacher) -> torch.Tensor:
        """d*(s, g) of Eq. (9): the goal reacher's symmetric step count (Eq. 5)."""
        return goal_reacher.distance(obs, goals)

    def train_step(self, batch: TransitionBatch, goal_reacher: GoalReacher | None) -> dict[str, torch.Tensor]:
        assert goal_reacher is not None, "the minpath encoder learns from a goal reacher's distances"
        obs = batch.observations
        goals = batch.next_observations[torch.randperm(len(obs), device=obs.device)]
        target = self.target_distance(obs, goals, goal_reacher)
        latent = self.net(torch.cat([obs, goals]))
        predicted = torch.linalg.vector_norm(latent[: len(obs)] - latent[len(obs):], dim=-1)
        loss = (predicted - target).pow(2).mean()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return {"latent_loss": loss.detach(), "minpath_distance": target.mean()}


@dataclass(frozen=True)
class _RouteTable:
    """The cells of one graph rebuild: a frozen copy of the encoder, its cells' seeds in that latent,
    and the symmetric route length between every two cells (steps; inf where there is none)."""

    net: nn.Module
    seeds: torch.Tensor
    routes: torch.Tensor

    @torch.no_grad()
    def distance(self, obs: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        cells = torch.cdist(self.net(torch.cat([obs, goals])).float(), self.seeds).argmin(-1)
        return self.routes[cells[: len(obs)], cells[len(obs):]]


class GraphEncoder(MinpathEncoder):
    """The minpath encoder whose d* is the route length through the data's graph (Eq. 9 with a data-graph d*).

    Every ``rebuild_every`` encoder steps (the first after ``graph_start``) the cells of the current
    latent and the graph the dataset's transitions draw between them are rebuilt, each edge lasting the
    goal reacher's one-way step count (:func:`~sb3_sc.planning.cells.latent_cells`, the planning agent's
    graph). d*(s, g) is then the mean of the shortest routes from the cell of s to that of g and back
    (Eq. 5's symmetrisation), cells taken in the latent of the rebuild. The goal reacher is trusted over
    one edge only, so long distances know the walls without long-horizon TD; alternating with the
    rebuilds refines the cells. Before the first rebuild, and for pairs with no route, d* is the
    goal reacher's, as in :class:`MinpathEncoder`.

    :param n_cells: cells of the graph. Coarse enough that the data crosses between neighbours in both
        directions: on the maze's 200k OU transitions, routes through 1,000 cells of the cpu model's latent
        are mostly one-way (6% of pairs joined both ways), through 300 cells 99% (cross-room Spearman
        with the geodesic 0.97)
    :param graph_start: encoder steps on the goal reacher's d* before the first graph
    :param rebuild_every: encoder steps between rebuilds
    :param min_count: an edge needs at least this many transitions
    :param max_transitions: dataset transitions drawn per rebuild
    """

    updates: torch.Tensor

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4,
                 n_cells: int = 300, graph_start: int = 5000, rebuild_every: int = 5000, min_count: int = 2,
                 max_transitions: int = 1_000_000) -> None:
        super().__init__(obs_dim, latent_dim, hidden_dim, learning_rate)
        for name, value in (("n_cells", n_cells), ("rebuild_every", rebuild_every), ("min_count", min_count),
                            ("max_transitions", max_transitions)):
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if graph_start < 0:
            raise ValueError(f"graph_start must be >= 0, got {graph_start}")
        self.n_cells, self.graph_start, self.rebuild_every = n_cells, graph_start, rebuild_every
        self.min_count, self.max_transitions = min_count, max_transitions
        self.register_buffer("updates", torch.tensor(0))  # saved: a resumed run rebuilds on schedule
        self._table: _RouteTable | None = None

    def rebuild_due(self) -> bool:
        """Whether the next encoder step needs a new graph (also after a load, which keeps no graph)."""
        n = int(self.updates)
        return n >= self.graph_start and (self._table is None or (n - self.graph_start) % self.rebuild_every == 0)

    @torch.no_grad()
    def rebuild(self, sampler: TransitionSampler, goal_reacher: GoalReacher) -> None:
        """Cells of the current latent and their timed graph from ``max_transitions`` random transitions."""
        rng = np.random.default_rng(int(torch.randint(2**31, (1,))))
        picked = torch.as_tensor(rng.choice(len(sampler), size=min(len(sampler), self.max_transitions),
                                            replace=False), device=sampler.device)
        ends = torch.stack([sampler.next_rows[picked] - 1, sampler.next_rows[picked]])
        rows, inverse = torch.unique(ends, return_inverse=True)
        states = sampler.observation_rows[rows]
        latent = torch.cat([self.net(chunk).float() for chunk in states.split(65_536)])

        def one_way_steps(starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
            as_tensor = lambda x: torch.as_tensor(x, device=states.device)  # noqa: E731
            return goal_reacher.one_way_steps(as_tensor(starts), as_tensor(goals)).float().cpu().numpy()

        cells = latent_cells(states.cpu().numpy(), latent, inverse.cpu().numpy(), self.n_cells, one_way_steps, rng,
                             self.min_count)
        one_way = cells.graph.distances()
        routes = torch.as_tensor(0.5 * (one_way + one_way.T), dtype=torch.float32, device=states.device)
        self._table = _RouteTable(copy.deepcopy(self.net).requires_grad_(False), cells.latent, routes)

    def target_distance(self, obs: torch.Tensor, goals: torch.Tensor, goal_reacher: GoalReacher) -> torch.Tensor:
        """Route length between the cells of s and g (Eq. 5 symmetrised); the goal reacher's where none."""
        if self._table is None:
            return goal_reacher.distance(obs, goals)
        routes = self._table.distance(obs, goals)
        missing = ~torch.isfinite(routes)
        if bool(missing.any()):
            routes[missing] = goal_reacher.distance(obs[missing], goals[missing])
        return routes

    def train_step(self, batch: TransitionBatch, goal_reacher: GoalReacher | None) -> dict[str, torch.Tensor]:
        logs = super().train_step(batch, goal_reacher)
        self.updates.add_(1)
        return logs


class TemporalEncoder(nn.Module):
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
        the geodesic below 0), 0.999 ranks them (0.907 over 3 seeds, ``results/latent_quality_maze_temporal.md``)
    :param expectile: tau of the expectile loss, in (0, 1): 0.5 is the data's own (mean) hitting time,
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
        0.907, 3 seeds; ``results/latent_quality_*_temporal_place.md``)
    """

    goal_dims: torch.Tensor | None

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4,
                 gamma: float = 0.99, expectile: float = 0.9, random_goal_ratio: float = 0.375,
                 tau: float = 0.005, goal_dims: Sequence[int] | None = None) -> None:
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
        self.optimizer = adam(self.nets.parameters(), learning_rate)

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

    def train_step(self, batch: TransitionBatch, goal_reacher: GoalReacher | None = None) -> dict[str, torch.Tensor]:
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
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        soft_update(self.nets, self.targets, self.tau)
        return {"latent_loss": loss.detach(), "temporal_distance": -values[0].mean().detach()}


class LaplacianEncoder(nn.Module):
    """phi(s), sqrt(d)-normalised, minimising ||phi(s) - phi(s')||^2 plus an orthonormality term (weight 1).

    controllable_agent's Laplacian loss:
    L = mean (phi(s) - phi(s'))^2 + [mean_{i != j} (phi phi^T)_ij^2 - 2 mean_i (phi phi^T)_ii].
    """

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4,
                 ortho_coef: float = 1.0) -> None:
        super().__init__()
        self.ortho_coef = ortho_coef
        self.net = feature_mlp(obs_dim, hidden_dim, latent_dim)
        self.net.apply(orthogonal_init)
        self.optimizer = adam(self.net.parameters(), learning_rate)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return l2_normalize(self.net(obs))

    def train_step(self, batch: TransitionBatch, goal_reacher: GoalReacher | None = None) -> dict[str, torch.Tensor]:
        n = len(batch.observations)
        phi = self(torch.cat([batch.observations, batch.next_observations]))
        phi_s, phi_next = phi[:n], phi[n:]
        smooth = (phi_s - phi_next).pow(2).mean()
        cov = phi_s @ phi_s.T
        off_diag = ~torch.eye(n, dtype=torch.bool, device=cov.device)
        ortho = cov[off_diag].pow(2).mean() - 2 * cov.diagonal().mean()
        loss = smooth + self.ortho_coef * ortho
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return {"latent_loss": loss.detach(), "laplacian_ortho": ortho.detach()}
