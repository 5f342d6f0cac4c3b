"""The graph that a dataset's transitions draw between regions of the state space.

Nodes are regions (cells of the latent, or clusters); there is a directed edge i -> j wherever the
data moves from i to j at least ``min_count`` times, so two sides of a wall are never joined,
however close a learned distance puts them. Each edge carries a duration in environment steps.
Shortest paths come from ``scipy.sparse.csgraph``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra


@dataclass(frozen=True)
class Routes:
    """Shortest paths from every node to one target node.

    :param target: the node every route ends at
    :param cost: (n_nodes,) cost of the cheapest route to ``target`` (inf: none)
    :param next_hop: (n_nodes,) the node after each node on its route (-9999 at the target and
        where there is no route, as scipy marks it)
    """

    target: int
    cost: np.ndarray
    next_hop: np.ndarray

    def path(self, start: int, max_hops: int | None = None) -> list[int]:
        """Nodes from ``start`` (included) to the target (included), or the first ``max_hops`` hops of them;
        ``[start]`` alone where no route exists."""
        nodes = [start]
        limit = len(self.next_hop) if max_hops is None else max_hops
        while nodes[-1] != self.target and len(nodes) <= limit and self.next_hop[nodes[-1]] >= 0:
            nodes.append(int(self.next_hop[nodes[-1]]))
        return nodes

    def reachable(self, node: int) -> bool:
        return bool(np.isfinite(self.cost[node]))


class TransitionGraph:
    """Directed graph of the moves the data makes between nodes.

    :param n_nodes: number of nodes
    :param sources: (E,) edge tails
    :param targets: (E,) edge heads (no self-loops, no repeated edge)
    :param steps: (E,) duration of each edge in environment steps (> 0)
    """

    def __init__(self, n_nodes: int, sources: np.ndarray, targets: np.ndarray, steps: np.ndarray) -> None:
        self.n_nodes = int(n_nodes)
        self.sources = np.asarray(sources, np.int64).reshape(-1)
        self.targets = np.asarray(targets, np.int64).reshape(-1)
        self.steps = np.asarray(steps, np.float64).reshape(-1)
        if not len(self.sources) == len(self.targets) == len(self.steps):
            raise ValueError(f"edge arrays differ in length: {len(self.sources)} sources, {len(self.targets)} "
                             f"targets, {len(self.steps)} steps")
        ends = np.concatenate([self.sources, self.targets])
        if len(ends) and (ends.min() < 0 or ends.max() >= self.n_nodes):
            raise ValueError(f"edge ends must be node ids in [0, {self.n_nodes}), got [{ends.min()}, {ends.max()}]")
        if np.any(self.sources == self.targets):
            raise ValueError("a transition graph has no self-loops")
        if np.any(~np.isfinite(self.steps)) or np.any(self.steps <= 0):
            raise ValueError("edge steps must be finite and > 0")
        if len(np.unique(self.sources * self.n_nodes + self.targets)) != len(self.sources):
            raise ValueError("repeated edge: each (source, target) pair appears once")

    @classmethod
    def count_edges(cls, node_of_state: np.ndarray, node_of_next: np.ndarray, n_nodes: int,
                    min_count: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The edges i -> j (i != j) that at least ``min_count`` transitions (s in i, s' in j) make.

        :return: sources, targets and the number of transitions along each edge
        """
        if min_count < 1:
            raise ValueError(f"min_count must be >= 1, got {min_count}")
        i, j = np.asarray(node_of_state, np.int64), np.asarray(node_of_next, np.int64)
        if i.shape != j.shape:
            raise ValueError(f"node_of_state has shape {i.shape}, node_of_next {j.shape}")
        moved = i != j
        pairs, counts = np.unique(i[moved] * n_nodes + j[moved], return_counts=True)
        kept = counts >= min_count
        return pairs[kept] // n_nodes, pairs[kept] % n_nodes, counts[kept]

    def __repr__(self) -> str:
        return f"TransitionGraph(nodes={self.n_nodes}, edges={len(self.sources)})"

    def adjacency(self) -> np.ndarray:
        """(n, n) bool: True where an edge i -> j exists."""
        adj = np.zeros((self.n_nodes, self.n_nodes), dtype=bool)
        adj[self.sources, self.targets] = True
        return adj

    def distances(self) -> np.ndarray:
        """(n, n) steps of the shortest route from each node (row) to each node (column); inf where none."""
        graph = csr_matrix((self.steps, (self.sources, self.targets)), shape=(self.n_nodes, self.n_nodes))
        return dijkstra(graph)

    def routes_to(self, target: int, step_cost: np.ndarray | None = None) -> Routes:
        """Cheapest routes from every node to ``target``, an edge i -> j costing its steps times
        ``step_cost[i]`` (the cost of a step spent in node i; 1 everywhere: routes in steps).

        :param step_cost: (n_nodes,) positive cost per step in each node
        """
        if not 0 <= target < self.n_nodes:
            raise ValueError(f"target must be a node id in [0, {self.n_nodes}), got {target}")
        per_step = np.ones(self.n_nodes) if step_cost is None else np.asarray(step_cost, np.float64)
        if per_step.shape != (self.n_nodes,) or np.any(per_step <= 0):
            raise ValueError(f"step_cost must be ({self.n_nodes},) and > 0")
        cost = self.steps * per_step[self.sources]
        # on the reversed graph, the shortest-path tree from the target gives each node its next hop
        reverse = csr_matrix((cost, (self.targets, self.sources)), shape=(self.n_nodes, self.n_nodes))
        dist, predecessors = dijkstra(reverse, indices=target, return_predecessors=True)
        return Routes(target, dist, predecessors)
