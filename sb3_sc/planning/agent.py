"""HierarchicalSC: a trained SC model's clusters choose where to go, its goal reacher drives there.

Three modes, all zero-shot (nothing is trained):

- ``"sc"``: the plain SC policy pi(s; w).
- ``"switch"`` (Appendix C.6): pi(s; w) until the agent enters the cluster that w values most,
  then the goal reacher to the best state of that cluster.
- ``"plan"``: value iteration on the cluster-level MDP (see :mod:`~sb3_sc.planning.cluster_mdp`)
  picks the destination cluster and its best state (the target); a shortest route to the target
  through a fine graph of the data (cells of the latent that the dataset's transitions connect)
  gives waypoints, and the goal reacher drives to the waypoint ``lookahead`` cells ahead,
  re-planned at every step; in the target's own cell it drives to the target itself.

The goal reacher is reliable over short distances, the data's transitions know the walls: the
planner only ever asks the goal reacher for a few cells' worth of path.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import torch

from sb3_sc.common.cells import latent_cells, nearest, timed_graph
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.io import atomic_path
from sb3_sc.common.tasks import normalize_task
from sb3_sc.common.transition_graph import Routes, TransitionGraph
from sb3_sc.planning.cluster_mdp import ClusterPlan, value_iteration

if TYPE_CHECKING:
    from sb3_sc.features.clustering import Clustering
    from sb3_sc.goal.reacher import GoalReacher
    from sb3_sc.sctd3 import SCTD3

MODES = ("auto", "plan", "switch", "sc")
PLACE_SHARE = 0.1  # auto mode plans for a task whose best clusters are at most this share of all
GIVE_UP = 15  # auto mode hands an episode to the SC policy after this many patience spans without progress
_ARRAYS = "graph.npz"
_SETTINGS = "settings.json"


class AgentState(NamedTuple):
    """Per-env state of :meth:`HierarchicalSC.predict`, one entry per env.

    :param switched: switch mode: the best cluster was entered this episode
    :param destination: plan mode: the destination cluster being headed for (-1: none yet)
    :param best_cost: plan mode: the lowest cost to go reached towards it
    :param stalled: plan mode: steps since the cost to go last fell (or since the last re-commit)
    :param waypoint: plan mode: the cell the env is committed to drive to (-1: none)
    :param unimproved: plan mode: steps since the cost to go last fell, not counting those in the destination
        cluster or committed to the target's cell (re-commits do not reset it)
    :param handed_over: auto mode: the plan gave up, the SC policy acts until the episode ends or the task is set
        again (online inference sets it as it learns; see :class:`HierarchicalSC`)
    """

    switched: np.ndarray
    destination: np.ndarray
    best_cost: np.ndarray
    stalled: np.ndarray
    waypoint: np.ndarray
    unimproved: np.ndarray
    handed_over: np.ndarray

    @classmethod
    def fresh(cls, n: int) -> AgentState:
        return cls(np.zeros(n, bool), np.full(n, -1, np.int64), np.full(n, np.inf), np.zeros(n, np.int64),
                   np.full(n, -1, np.int64), np.zeros(n, np.int64), np.zeros(n, bool))


@dataclass(frozen=True)
class Plan:
    """Where the agent is heading, as of its last :meth:`HierarchicalSC.predict` (first env of the batch).

    :param clusters: cluster route from the agent's cluster to the destination (value iteration)
    :param cells: cell route from the agent's cell to the target's cell (``"plan"`` mode)
    :param waypoints: (len(cells), obs_dim) representative state of each cell on the route
    :param goal: the state the goal reacher is driving to now (None: the SC policy acts)
    :param target: the best state of the destination cluster
    """

    clusters: list[int]
    cells: list[int]
    waypoints: np.ndarray
    goal: np.ndarray | None
    target: np.ndarray


class HierarchicalSC:
    """Zero-shot control with a trained minpath SCTD3: its clusters choose, its goal reacher drives.

    :param model: a trained :class:`~sb3_sc.SCTD3` with a goal reacher (``features="minpath"``)
        and clusters (``clustering`` not None)
    :param dataset: the data whose transitions draw the graphs (default: ``model.dataset``)
    :param mode: ``"plan"``, ``"switch"`` or ``"sc"`` (see the module docstring), or ``"auto"`` (None):
        each task's own, by :func:`task_mode` (plan for a place to reach, the plain SC policy for a way of
        moving); an episode it chose to plan goes on with the plain SC policy once its cost to go has not fallen for
        ``GIVE_UP * patience`` steps on the way to its destination (a route whose hops the goal reacher cannot
        make, e.g. MountainCar's, where each waypoint needs the momentum of a swing)
    :param n_cells: cells of the fine navigation graph, seeded by dataset states drawn at random (so
        cells are dense where the data is): every state belongs to the cell whose seed is nearest in the
        latent, and a cell's state (the goal reacher's waypoint) is the mean of its members
    :param lookahead: the goal reacher commits to the cell this many hops ahead on the route; a shorter one
        (1-2) follows the route's corners more closely, at some speed, where a straight drive to a farther cell
        cuts a wall's corner and stalls against it (``results/planner_sweep/``)
    :param patience: plan mode: after this many steps without progress along the route (its cost to
        go did not fall), the goal reacher aims at the next cell only, until progress resumes
    :param min_count: an edge needs at least this many dataset transitions
    :param max_transitions: transitions of the dataset used to draw the graphs (a random subset beyond)
    :param seed: seeds the choice of cells and of the transitions used
    """

    def __init__(self, model: SCTD3, dataset: OfflineDataset | None = None, mode: str | None = None,
                 n_cells: int = 1000, lookahead: int = 3, patience: int = 20, min_count: int = 2,
                 max_transitions: int = 1_000_000, seed: int = 0) -> None:
        self._check_model(model)
        self.model = model
        data = dataset if dataset is not None else model.dataset
        if data is None:
            raise ValueError("HierarchicalSC needs a dataset to draw its graphs: pass dataset= or give the model "
                             "one (or load a saved agent with HierarchicalSC.load)")
        self.mode = _check_mode(mode or "auto")
        self.lookahead, self.patience = _positive("lookahead", lookahead), _positive("patience", patience)
        self.n_cells, self.min_count = _positive("n_cells", n_cells), _positive("min_count", min_count)
        self._build(data, _positive("max_transitions", max_transitions), seed)
        self._after_build()

    # --- construction ------------------------------------------------------------------------

    @staticmethod
    def unsupported_reason(model: object) -> str | None:
        """Why ``model`` cannot drive a planning agent, or None when it can."""
        policy = getattr(model, "policy", None)
        if getattr(policy, "goal_reacher", None) is None:
            return ("HierarchicalSC needs a model with a goal reacher (SCTD3 with features='minpath' or 'graph', "
                    "or goal_reacher_kwargs={} with the others)")
        clusterer = getattr(policy, "clusterer", None)
        if clusterer is None or not bool(clusterer.fitted):
            return ("HierarchicalSC needs a trained clustered model (SCTD3 with clustering='kmeans' or 'kcenters', "
                    "after learn())")
        return None

    @classmethod
    def supports(cls, model: object) -> bool:
        """Whether ``model`` can drive a planning agent: a trained, clustered SCTD3 with a goal reacher."""
        return cls.unsupported_reason(model) is None

    @classmethod
    def _check_model(cls, model: object) -> None:
        reason = cls.unsupported_reason(model)
        if reason is not None:
            raise ValueError(reason)

    @torch.no_grad()
    def _build(self, data: OfflineDataset, max_transitions: int, seed: int) -> None:
        rng = np.random.default_rng(seed)
        picked = np.sort(rng.choice(len(data), size=min(len(data), max_transitions), replace=False))
        # the rows of the s and s' of the picked transitions, each once (s' of one is s of the next)
        rows, inverse = np.unique(np.concatenate([data.next_rows[picked] - 1, data.next_rows[picked]]),
                                  return_inverse=True)
        states = data.observation_rows[rows]
        latent = self._latent(states)
        m = len(picked)
        cells = latent_cells(states, latent, inverse.reshape(2, m), self.n_cells, self._one_way_steps, rng,
                             self.min_count)
        self._cell_latent, self.cell_states, self.cell_graph = cells.latent, cells.states, cells.graph
        cluster = self._clusterer.predict(latent).cpu().numpy()
        self.cluster_states = self._medoids(states, latent, cluster, self.model.task_dim)
        self.cluster_graph = timed_graph(cluster[inverse[:m]], cluster[inverse[m:]], self.cluster_states,
                                         self._one_way_steps, self.min_count)

    def _one_way_steps(self, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The goal reacher's one-way step counts between states: the duration of a graph edge."""
        return self._goal_reacher.one_way_steps(self._tensor(states), self._tensor(goals)).cpu().numpy()

    def _medoids(self, states: np.ndarray, latent: torch.Tensor, cluster: np.ndarray, d: int) -> np.ndarray:
        """(d, obs_dim) for each cluster, its state nearest to the cluster's centre (zeros if it holds none)."""
        centers = self._clusterer.centers.float()
        gap = torch.linalg.vector_norm(latent - centers[torch.as_tensor(cluster, device=latent.device)], dim=-1)
        out = np.zeros((d, states.shape[1]), np.float32)
        order = np.lexsort((gap.cpu().numpy(), cluster))  # by cluster, then by distance to its centre
        first = np.unique(cluster[order], return_index=True)
        out[first[0]] = states[order[first[1]]]
        return out

    def _after_build(self) -> None:
        self._cell_cluster = self.model.cluster(self.cell_states)
        self._task: np.ndarray | None = None
        self._plan: ClusterPlan | None = None
        self._targets: np.ndarray | None = None
        self._routes: dict[int, Routes] = {}
        self._state: AgentState | None = None
        self._last_plan: Plan | None = None
        self._task_mode = "plan"
        self._auto_chose = True

    # --- tasks -------------------------------------------------------------------------------

    def set_reward(self, next_observations: np.ndarray, rewards: np.ndarray) -> np.ndarray:
        """Infer w from reward samples (Eq. 10) and aim each cluster at its best sample state.

        The target of a cluster is the mean of its best-rewarded samples (those within 1% of the
        reward range of its maximum): for a goal, the goal at rest.

        :return: the task w
        """
        obs = np.asarray(next_observations, np.float32).reshape(-1, self.model.obs_dim)
        r = np.asarray(rewards, np.float64).reshape(-1)
        if len(r) != len(obs):
            raise ValueError(f"{len(obs)} next observations but {len(r)} rewards")
        if len(r) == 0:
            raise ValueError("set_reward needs at least one reward sample")
        w = self.model.infer_task(obs, r)
        targets = self.cluster_states.copy()
        cluster = self.model.cluster(obs)
        margin = 0.01 * max(float(r.max() - r.min()), 1e-12)
        for c in np.unique(cluster):
            members = np.flatnonzero(cluster == c)
            targets[c] = obs[members[r[members] >= r[members].max() - margin]].mean(0)
        self._set(w, targets)
        return w

    def set_task(self, w: np.ndarray, kind: str | None = None) -> None:
        """Use the task vector ``w`` directly; each cluster's target is its representative state.

        :param kind: ``"place"``: head for the nearest of the clusters tied for the best ``w`` however far,
            in ``"plan"`` mode whatever :func:`task_mode` says and without handing over to the SC policy (an
            explorer's unseen clusters: many tie for best, each a place to reach). Its route is value
            iteration on the indicator of those clusters, which charges nothing on the way: on ``w`` itself the
            discount outweighs a place several hundred steps away (gamma^500 = 0.007 at gamma 0.99) against any
            small difference of ``w`` nearby
        """
        w = np.asarray(w, np.float32).reshape(-1)
        if w.shape != (self.model.task_dim,):
            raise ValueError(f"task must have shape ({self.model.task_dim},), got {w.shape}")
        if kind not in (None, "place"):
            raise ValueError(f"kind must be None or 'place', got {kind!r}")
        if kind == "place":
            best = (w >= w.max() - 1e-6 * max(abs(float(w.max())), 1e-12)).astype(np.float32)
            self._set(w, self.cluster_states.copy(), "plan", plan_for=best)
        else:
            self._set(w, self.cluster_states.copy())

    def set_goal(self, goal: np.ndarray) -> np.ndarray:
        """Head for the state ``goal``: the task of its cluster (w = its indicator, on the sphere), whose
        target is the goal itself. In ``"plan"`` mode this is goal-conditioned navigation through the graph.

        :return: the task w
        """
        goal = np.asarray(goal, np.float32).reshape(-1)
        if goal.shape != (self.model.obs_dim,):
            raise ValueError(f"goal must have shape ({self.model.obs_dim},), got {goal.shape}")
        indicator = np.zeros(self.model.task_dim, np.float32)
        indicator[int(self.model.cluster(goal[None])[0])] = 1.0
        w = normalize_task(torch.as_tensor(indicator), center=True).numpy()
        self._set(w, np.repeat(goal[None], self.model.task_dim, axis=0))
        return w

    def _set(self, w: np.ndarray, targets: np.ndarray, mode: str | None = None,
             plan_for: np.ndarray | None = None) -> None:
        """Act on ``w``, heading to ``targets`` (one per cluster); ``plan_for``: the reward the cluster plan
        maximises instead of ``w``."""
        self._task, self._targets = np.asarray(w, np.float32), targets
        self._task_mode = mode or task_mode(self._task)
        self._auto_chose = mode is None  # the mode is task_mode's: in auto mode, it may hand over (predict)
        self._plan = value_iteration(self.cluster_graph, w if plan_for is None else plan_for, self.model.gamma)
        self._routes = {}
        self.reset()

    @property
    def task(self) -> np.ndarray | None:
        """The current task vector w."""
        return self._task

    @property
    def acting_mode(self) -> str:
        """The mode the agent acts in for its current task: :attr:`mode`, or in ``"auto"`` the task's
        (:func:`task_mode`)."""
        return self._task_mode if self.mode == "auto" else self.mode

    @property
    def plan(self) -> Plan | None:
        """The route of the first env of the last :meth:`predict` (None before any)."""
        return self._last_plan

    def reset(self) -> None:
        """Start a new episode for every env (forget switches and progress)."""
        self._state = None

    # --- acting ------------------------------------------------------------------------------

    @torch.no_grad()
    def predict(self, observation: np.ndarray, state: AgentState | None = None,
                episode_start: np.ndarray | None = None, deterministic: bool = True) -> tuple[np.ndarray, AgentState]:
        """Actions for a batch of observations (or one), SB3-style (the agent is deterministic).

        :param state: per-env state returned by the previous call (None: the agent's own)
        :param episode_start: (n,) True where an episode starts (that env's state is reset)
        :return: the actions and the per-env :class:`AgentState`
        """
        if self._task is None or self._plan is None or self._targets is None:
            raise ValueError("no task: call set_reward(next_observations, rewards) or set_task(w) first")
        obs = np.asarray(observation, np.float32)
        single = obs.ndim == 1
        obs = obs.reshape(-1, self.model.obs_dim)
        envs = self._env_state(len(obs), state, episode_start)
        latent = self._latent(obs)
        cluster = self._clusterer.predict(latent).cpu().numpy()
        goals: list[np.ndarray | None] = [None] * len(obs)
        mode = self.acting_mode
        best = int(np.argmax(self._task)) if mode == "switch" else int(self._plan.destination[cluster[0]])
        if mode == "plan":
            cell = nearest(latent, self._cell_latent)
            goals = [None if envs.handed_over[i] else self._waypoint(envs, i, int(cell[i]), int(cluster[i]))
                     for i in range(len(obs))]
            if self.mode == "auto" and self._auto_chose:  # a route the goal reacher cannot follow: the SC policy
                envs.handed_over[:] |= envs.unimproved >= GIVE_UP * self.patience
                goals = [None if handed else goal for goal, handed in zip(goals, envs.handed_over)]
        elif mode == "switch":  # the SC policy until the cluster that w values most is entered (C.6)
            envs.switched[:] |= cluster == best
            goals = [self._targets[best] if s else None for s in envs.switched]
        if mode != "plan" or envs.handed_over[0]:  # the SC policy acts (or the switch's goal reacher)
            self._last_plan = Plan(self._plan.route(int(cluster[0])), [], np.zeros((0, obs.shape[1]), np.float32),
                                   goals[0], self._targets[best])
        self._state = envs
        actions = self._act(obs, goals)
        return (actions[0] if single else actions), envs._replace(**{k: v.copy() for k, v in envs._asdict().items()})

    def _env_state(self, n: int, state: AgentState | None, episode_start: np.ndarray | None) -> AgentState:
        """A copy of ``state`` (or of the agent's own), fresh for envs whose episode starts."""
        state = state if state is not None else self._state
        if state is None or len(state.switched) != n:
            state = AgentState.fresh(n)
        state = AgentState(*(np.array(field, copy=True) for field in state))
        if episode_start is not None:
            start = np.asarray(episode_start, dtype=bool).reshape(-1)
            fresh = AgentState.fresh(n)
            for field, new in zip(state, fresh):
                field[start] = new[start]
        return state

    def _waypoint(self, envs: AgentState, i: int, cell: int, cluster: int) -> np.ndarray:
        """The state the goal reacher drives env ``i`` to from ``cell`` (in ``cluster``).

        The env commits to a waypoint cell ``lookahead`` hops ahead on the route to the destination's
        target and keeps it until it is reached (a cell no farther from the target), so that flickering
        between neighbouring cells does not make the goal flicker; the target itself once it is that
        close. An env whose cost to go has not fallen for ``patience`` steps (a straight drive to a cell
        several hops ahead can cut a wall's corner) commits to the next cell on its route instead; if that
        is the cell it is already stuck on (a hop the goal reacher does not make, e.g. from rest against a
        wall), to the cell ``lookahead`` hops ahead.
        """
        assert self._plan is not None and self._targets is not None
        destination = int(self._plan.destination[cluster])
        target = self._targets[destination]
        routes = self._routes_to(destination)
        cost = float(routes.cost[cell])
        if destination != envs.destination[i]:
            envs.destination[i], envs.best_cost[i], envs.stalled[i], envs.waypoint[i] = destination, cost, 0, -1
            envs.unimproved[i] = 0
        elif cost < envs.best_cost[i]:
            envs.best_cost[i], envs.stalled[i], envs.unimproved[i] = cost, 0, 0
        else:
            envs.stalled[i] += 1
            envs.unimproved[i] += int(cluster != destination and envs.waypoint[i] != routes.target)  # on the way
        stuck = envs.stalled[i] >= self.patience
        reached = envs.waypoint[i] < 0 or cost <= routes.cost[envs.waypoint[i]]
        if reached or stuck:
            path = routes.path(cell, 1 if stuck else self.lookahead)
            if stuck and path[-1] == envs.waypoint[i]:  # stuck on that very hop: aim past it
                path = routes.path(cell, self.lookahead)
            envs.waypoint[i] = path[-1]
            if stuck:
                envs.stalled[i] = 0
        waypoint = int(envs.waypoint[i])
        close = waypoint == routes.target or not routes.reachable(cell)
        goal = target if close else self.cell_states[waypoint]
        if i == 0:
            full = routes.path(cell)
            self._last_plan = Plan(self._plan.route(cluster), full, self.cell_states[full], goal, target)
        return goal

    def _routes_to(self, destination: int) -> Routes:
        """Routes to the cell of ``destination``'s target; a step costs its regret, the reward given up by
        being in a cell's cluster instead of the destination (plus a small step cost)."""
        if destination not in self._routes:
            assert self._task is not None and self._targets is not None
            target_cell = int(nearest(self._latent(self._targets[destination][None]), self._cell_latent)[0])
            w = self._task.astype(np.float64)
            regret = np.clip(w[destination] - w[self._cell_cluster], 0.0, None)
            step_cost = regret + 1e-3 * max(float(np.abs(w).max()), 1e-6)
            self._routes[destination] = self.cell_graph.routes_to(target_cell, step_cost)
        return self._routes[destination]

    @torch.no_grad()
    def _act(self, obs: np.ndarray, goals: list[np.ndarray | None]) -> np.ndarray:
        """The goal reacher's action towards each goal; the SC policy pi(s; w) where there is none."""
        model = self.model
        actions = np.zeros((len(obs), *model.action_space.shape), np.float32)
        driven = np.array([g is not None for g in goals])
        if driven.any():
            goal = np.stack([g for g in goals if g is not None]).astype(np.float32)
            sg = self._tensor(np.concatenate([obs[driven], goal], -1))
            raw = self._goal_reacher.actor(sg).cpu().numpy()
            actions[driven] = np.clip(model.policy.unscale_action(raw), model.action_space.low,
                                      model.action_space.high)
        if (~driven).any():
            actions[~driven], _ = model.predict(obs[~driven], deterministic=True, task=self._task)
        return actions

    # --- helpers -----------------------------------------------------------------------------

    @property
    def _clusterer(self) -> Clustering:
        """The model's clusters (a planning agent's model has them: :meth:`unsupported_reason`)."""
        clusterer = self.model.policy.clusterer
        assert clusterer is not None  # checked when the agent was built or loaded
        return clusterer

    @property
    def _goal_reacher(self) -> GoalReacher:
        """The model's goal reacher (a planning agent's model has one: :meth:`unsupported_reason`)."""
        reacher = self.model.policy.goal_reacher
        assert reacher is not None  # checked when the agent was built or loaded
        return reacher

    def _tensor(self, x: np.ndarray) -> torch.Tensor:
        """``x`` as float32 on the model's device."""
        return torch.as_tensor(x, dtype=torch.float32, device=self.model.device)

    def _latent(self, states: np.ndarray, chunk: int = 65_536) -> torch.Tensor:
        """varphi of ``states`` (N, latent_dim), in chunks."""
        encoder = self.model.policy.encoder
        return torch.cat([encoder(self._tensor(states[i:i + chunk])).float()
                          for i in range(0, len(states), chunk)])

    # --- persistence -------------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        """Write the graphs and representative states (no dataset, no model) to a zip, atomically."""
        path = Path(path)
        arrays: dict[str, Any] = {"cell_states": self.cell_states, "cell_latent": self._cell_latent.cpu().numpy(),
                  "cluster_states": self.cluster_states}
        for name, graph in (("cell", self.cell_graph), ("cluster", self.cluster_graph)):
            arrays.update({f"{name}_sources": graph.sources, f"{name}_targets": graph.targets,
                           f"{name}_steps": graph.steps, f"{name}_nodes": np.array(graph.n_nodes)})
        settings = {"mode": self.mode, "n_cells": self.n_cells, "lookahead": self.lookahead, "patience": self.patience,
                    "min_count": self.min_count, "obs_dim": self.model.obs_dim, "task_dim": self.model.task_dim}
        with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w") as archive:
            with archive.open(_ARRAYS, "w") as f:
                np.savez(f, **arrays)
            archive.writestr(_SETTINGS, json.dumps(settings))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike, model: SCTD3, mode: str | None = None,
             lookahead: int | None = None) -> HierarchicalSC:
        """An agent saved by :meth:`save`, acting with ``model`` (the model it was built from).

        :param mode: override the saved mode
        :param lookahead: override the saved lookahead
        """
        cls._check_model(model)
        try:
            with zipfile.ZipFile(path) as archive:
                settings = json.loads(archive.read(_SETTINGS))
                with archive.open(_ARRAYS) as f:
                    arrays = dict(np.load(f))
        except (OSError, KeyError, zipfile.BadZipFile, ValueError) as err:
            raise ValueError(f"{path}: not a saved HierarchicalSC ({err})") from err
        if (settings["obs_dim"], settings["task_dim"]) != (model.obs_dim, model.task_dim):
            raise ValueError(f"{path}: saved for obs dim {settings['obs_dim']} and task dim {settings['task_dim']}, "
                             f"the model has {model.obs_dim} and {model.task_dim}")
        agent = cls.__new__(cls)
        agent.model = model
        agent.mode = _check_mode(mode or settings["mode"])
        agent.lookahead = _positive("lookahead", lookahead or settings["lookahead"])
        agent.patience = _positive("patience", settings["patience"])
        agent.n_cells, agent.min_count = settings["n_cells"], settings["min_count"]
        agent.cell_states, agent.cluster_states = arrays["cell_states"], arrays["cluster_states"]
        agent._cell_latent = agent._tensor(arrays["cell_latent"])
        agent.cell_graph, agent.cluster_graph = (
            TransitionGraph(int(arrays[f"{name}_nodes"]), arrays[f"{name}_sources"], arrays[f"{name}_targets"],
                            arrays[f"{name}_steps"]) for name in ("cell", "cluster"))
        agent._after_build()
        return agent


def task_mode(w: np.ndarray, place_share: float = PLACE_SHARE) -> str:
    """The mode for the task ``w``: ``"plan"`` where the task is a place to reach, ``"sc"`` where it is a way of moving.

    A place is valued by few clusters: those whose w is within half of w's range of its maximum are one,
    or at most ``place_share`` of all (a goal or a target room: 1 to 5 of the maze's 100 clusters). A way of
    moving is valued all along the motion (walker's stand, walk, run and flip: 14 to 18 of 50), where the
    planner's drive to one best state and its wait there return far less than the plain SC policy
    (results/planning_mode_rule/planning_mode_rule.md, results/dmc_planning/walker.md).
    """
    w = np.asarray(w, np.float64).reshape(-1)
    spread = float(w.max() - w.min())
    if spread <= 0:
        return "sc"  # no preference anywhere: nothing to plan for
    best = int((w >= w.max() - 0.5 * spread).sum())
    return "plan" if best <= max(1.0, place_share * len(w)) else "sc"


def _check_mode(mode: str) -> str:
    if mode not in MODES:
        raise ValueError(f"Unknown mode {mode!r}: expected one of {MODES}")
    return mode


def _positive(name: str, value: int) -> int:
    if int(value) < 1:
        raise ValueError(f"{name} must be >= 1, got {value}")
    return int(value)
