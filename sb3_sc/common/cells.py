"""Cells of the latent that a dataset's transitions connect, each edge timed in steps.

One construction shared by the planning agent (its fine navigation graph) and by the graph feature
learner (whose Eq. 9 target is the shortest route through it): cells seeded by data states drawn at
random (so cells are dense where the data is), every state in the cell whose seed is nearest in the
latent, an edge wherever the data moves between two cells often enough, lasting the goal reacher's
one-way step count between the cells' mean states.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from sb3_sc.common.transition_graph import TransitionGraph

StepCount = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(sources (n, obs_dim), goals (n, obs_dim)) -> (n,) one-way steps from each source to its goal."""


@dataclass(frozen=True)
class LatentCells:
    """Cells of the latent and the graph the data draws between them.

    :param latent: (C, latent_dim) each cell's seed in the latent (a state belongs to the nearest seed)
    :param states: (C, obs_dim) mean state of each cell's members
    :param member: (N,) cell of each of the states the cells were built from
    :param graph: the data's moves between cells, each edge lasting its one-way step count
    """

    latent: torch.Tensor
    states: np.ndarray
    member: np.ndarray
    graph: TransitionGraph


def nearest(points: torch.Tensor, centres: torch.Tensor, chunk: int = 65_536) -> np.ndarray:
    """(N,) index of the nearest of ``centres`` for each of ``points`` (chunked cdist)."""
    return torch.cat([torch.cdist(points[i:i + chunk], centres).argmin(-1)
                      for i in range(0, len(points), chunk)]).cpu().numpy()


def group_means(states: np.ndarray, group: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """(n, dim) mean of the ``states`` in each of the n groups; a group left empty (its seed state is
    repeated in the data and another copy took its members) keeps its seed state from ``seeds``."""
    n = len(seeds)
    sums = np.zeros((n, states.shape[1]), np.float64)
    np.add.at(sums, group, states)
    counts = np.bincount(group, minlength=n)[:, None]
    return np.where(counts > 0, sums / np.maximum(counts, 1), seeds).astype(np.float32)


def timed_graph(node_of_state: np.ndarray, node_of_next: np.ndarray, node_states: np.ndarray,
                one_way_steps: StepCount, min_count: int = 2) -> TransitionGraph:
    """The edges at least ``min_count`` transitions make, each lasting ``one_way_steps`` between the
    nodes' states (at least 1)."""
    src, dst, _ = TransitionGraph.count_edges(node_of_state, node_of_next, len(node_states), min_count)
    steps = np.maximum(np.asarray(one_way_steps(node_states[src], node_states[dst]), np.float64), 1.0)
    return TransitionGraph(len(node_states), src, dst, steps)


def latent_cells(states: np.ndarray, latent: torch.Tensor, transitions: np.ndarray, n_cells: int,
                 one_way_steps: StepCount, rng: np.random.Generator, min_count: int = 2) -> LatentCells:
    """Cells of ``latent`` and the data's timed graph between them.

    :param states: (N, obs_dim) distinct data states
    :param latent: (N, latent_dim) their latent
    :param transitions: (2, m) index into ``states`` of each transition's s (row 0) and s' (row 1)
    :param n_cells: cells (at most N), seeded by states drawn at random without replacement
    :param one_way_steps: step count between states, the edges' durations (the goal reacher's)
    :param rng: draws the seeds
    :param min_count: an edge needs at least this many transitions
    """
    if n_cells < 1:
        raise ValueError(f"n_cells must be >= 1, got {n_cells}")
    transitions = np.asarray(transitions)
    if transitions.ndim != 2 or len(transitions) != 2:
        raise ValueError(f"transitions must have shape (2, m), got {transitions.shape}")
    seeds = np.sort(rng.choice(len(states), size=min(n_cells, len(states)), replace=False))
    seed_latent = latent[seeds]
    member = nearest(latent, seed_latent)
    cell_states = group_means(states, member, states[seeds])
    cell = member[transitions]
    graph = timed_graph(cell[0], cell[1], cell_states, one_way_steps, min_count)
    return LatentCells(seed_latent, cell_states, member, graph)
