"""The graph encoder: Eq. (9) with d* the route length through the data's graph of cells."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from sb3_sc.common.cells import latent_cells
from sb3_sc.common.networks import OptimizerFactory, adam
from sb3_sc.common.sampler import TransitionBatch, TransitionSampler
from sb3_sc.features.base import FeatureContext, register_feature_learner
from sb3_sc.features.minpath import MinpathEncoder
from sb3_sc.goal.reacher import GoalReacher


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


@register_feature_learner("graph")
class GraphEncoder(MinpathEncoder):
    """The minpath encoder whose d* is the route length through the data's graph (Eq. 9 with a data-graph d*).

    Every ``rebuild_every`` encoder steps (the first after ``graph_start``) the cells of the current
    latent and the graph the dataset's transitions draw between them are rebuilt, each edge lasting the
    goal reacher's one-way step count (:func:`~sb3_sc.common.cells.latent_cells`, the planning agent's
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

    needs_dataset = True
    updates: torch.Tensor

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4,
                 optimizer: OptimizerFactory = adam, n_cells: int = 300, graph_start: int = 5000,
                 rebuild_every: int = 5000, min_count: int = 2,
                 max_transitions: int = 1_000_000) -> None:
        super().__init__(obs_dim, latent_dim, hidden_dim, learning_rate, optimizer)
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

    def get_extra_state(self) -> dict[str, Any]:
        """The route table in the state dict (tensors only, as SB3's ``weights_only`` load takes): a saved and
        loaded model goes on training with the graph of its last rebuild, as an uninterrupted one does."""
        if self._table is None:
            return {}
        return {"net": self._table.net.state_dict(), "seeds": self._table.seeds, "routes": self._table.routes}

    def set_extra_state(self, state: dict[str, Any]) -> None:
        if not state:
            self._table = None
            return
        net = copy.deepcopy(self.net).requires_grad_(False)
        net.load_state_dict(state["net"])
        device = self.updates.device  # torch moves parameters and buffers into place, but not extra state
        self._table = _RouteTable(net, state["seeds"].to(device), state["routes"].to(device))

    def _apply(self, fn: Any, *args: Any, **kwargs: Any) -> GraphEncoder:
        super()._apply(fn, *args, **kwargs)
        if self._table is not None:  # not a submodule (its copy of the net must not train): moved by hand
            table = self._table
            self._table = _RouteTable(table.net._apply(fn, *args, **kwargs), fn(table.seeds), fn(table.routes))
        return self

    def _load_from_state_dict(self, state_dict: dict[str, Any], prefix: str, *args: Any) -> None:
        state_dict.setdefault(prefix + "_extra_state", {})  # a state dict that holds no table: no graph yet
        super()._load_from_state_dict(state_dict, prefix, *args)

    def rebuild_due(self) -> bool:
        """Whether the next encoder step needs a new graph."""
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

    def train_step(self, batch: TransitionBatch, context: FeatureContext) -> dict[str, torch.Tensor]:
        if self.rebuild_due():
            assert context.sampler is not None and context.goal_reacher is not None  # offline, with a goal reacher
            self.rebuild(context.sampler, context.goal_reacher)
        logs = super().train_step(batch, context)
        self.updates.add_(1)
        return logs
