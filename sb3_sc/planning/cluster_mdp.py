"""Value iteration on the cluster-level MDP: which cluster to head for under a task w.

The clusters are the states of a semi-MDP. In cluster i the agent either stays for good, earning
w_i per step (value w_i / (1 - gamma)), or moves along an edge i -> j of the data's cluster graph,
which takes k_ij steps spent in i:

    Q(i, stay) = w_i / (1 - gamma)
    Q(i, j)    = w_i (1 - gamma^k_ij) / (1 - gamma) + gamma^k_ij V(j)
    V(i)       = max(Q(i, stay), max_j Q(i, j))

w_i is the task's reward of cluster i (Eq. 10: the mean reward of its samples), so phi.w is the
per-step reward. For a single goal the greedy policy is the shortest way to the goal's cluster;
with two goals it weighs value against distance, and it goes round a penalised region when the
detour costs less than crossing it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sb3_sc.common.transition_graph import TransitionGraph


@dataclass(frozen=True)
class ClusterPlan:
    """The greedy policy of the cluster semi-MDP for one task.

    :param values: (d,) V(i)
    :param next_cluster: (d,) the cluster each cluster moves to (itself: stay)
    :param destination: (d,) the cluster each cluster's greedy route ends in (where it stays)
    """

    values: np.ndarray
    next_cluster: np.ndarray
    destination: np.ndarray

    def route(self, start: int) -> list[int]:
        """Clusters from ``start`` to its destination, both included."""
        clusters = [start]
        while clusters[-1] != self.next_cluster[clusters[-1]] and len(clusters) <= len(self.values):
            clusters.append(int(self.next_cluster[clusters[-1]]))
        return clusters


def value_iteration(graph: TransitionGraph, w: np.ndarray, gamma: float, tol: float = 1e-6,
                    max_iterations: int = 100_000) -> ClusterPlan:
    """Solve the semi-MDP above for the task ``w`` (d,) on the cluster graph ``graph``.

    Ties go to staying (a move must gain more than ``tol`` relative to the value scale), so the
    greedy routes never cycle.

    :raises ValueError: if ``w`` does not have one entry per node
    """
    w = np.asarray(w, np.float64).reshape(-1)
    if w.shape != (graph.n_nodes,):
        raise ValueError(f"w has {w.size} entries, the cluster graph {graph.n_nodes} nodes")
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"gamma must be in (0, 1), got {gamma}")
    src, dst = graph.sources, graph.targets
    carry = gamma ** graph.steps  # discount over each edge's duration
    earned = w[src] * (1.0 - carry) / (1.0 - gamma)
    stay = w / (1.0 - gamma)
    scale = tol * max(float(np.abs(stay).max()), 1e-12)
    values = stay.copy()
    for _ in range(max_iterations):
        moves = earned + carry * values[dst]
        new = stay.copy()
        np.maximum.at(new, src, moves)
        converged = float(np.abs(new - values).max()) <= scale
        values = new
        if converged:
            break
    moves = earned + carry * values[dst]
    best_move = np.full(graph.n_nodes, -np.inf)
    np.maximum.at(best_move, src, moves)
    next_cluster = np.arange(graph.n_nodes)
    for edge in np.flatnonzero(moves >= best_move[src]):  # the argmax edge of each node
        i = src[edge]
        if best_move[i] > stay[i] + scale and next_cluster[i] == i:
            next_cluster[i] = dst[edge]
    destination = np.array([_follow(next_cluster, i) for i in range(graph.n_nodes)])
    return ClusterPlan(values, next_cluster, destination)


def _follow(next_cluster: np.ndarray, start: int) -> int:
    node = start
    for _ in range(len(next_cluster)):
        if next_cluster[node] == node:
            return node
        node = int(next_cluster[node])
    return node
