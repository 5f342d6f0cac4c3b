"""Free-space geometry of the 2-D mazes: start sampling, coverage grids, reachability."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box2D:
    """An axis-aligned rectangle ``[x_min, x_max] x [y_min, y_max]``."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask of the points of ``xy`` (N, 2) inside the rectangle."""
        return (
            (xy[:, 0] >= self.x_min) & (xy[:, 0] <= self.x_max) & (xy[:, 1] >= self.y_min) & (xy[:, 1] <= self.y_max)
        )


@dataclass(frozen=True)
class MazeGeometry:
    """Where a point agent's centre may be: inside ``bounds``, outside every ``obstacles`` box.

    Obstacles are already inflated by the agent's radius, so ``is_free`` answers for the centre.
    """

    bounds: Box2D
    obstacles: tuple[Box2D, ...]

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask (N,) of the free points of ``xy`` (N, 2)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        free = self.bounds.contains(xy)
        for box in self.obstacles:
            free &= ~box.contains(xy)
        return free

    def sample_free(self, rng: np.random.RandomState | np.random.Generator, n: int = 1) -> np.ndarray:
        """``n`` points drawn uniformly from the free space (rejection sampling), shape (n, 2)."""
        out = np.empty((0, 2))
        b = self.bounds
        while len(out) < n:
            cand = np.stack(
                [rng.uniform(b.x_min, b.x_max, size=2 * n), rng.uniform(b.y_min, b.y_max, size=2 * n)], axis=1
            )
            out = np.concatenate([out, cand[self.is_free(cand)]])
        return out[:n]

    def grid(self, resolution: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell edges along x and y and the (resolution, resolution) mask of free cell centres.

        The mask is indexed ``[iy, ix]`` (row = y), as ``np.histogram2d(y, x)`` and ``imshow`` expect.
        """
        b = self.bounds
        x_edges = np.linspace(b.x_min, b.x_max, resolution + 1)
        y_edges = np.linspace(b.y_min, b.y_max, resolution + 1)
        xc = 0.5 * (x_edges[1:] + x_edges[:-1])
        yc = 0.5 * (y_edges[1:] + y_edges[:-1])
        gx, gy = np.meshgrid(xc, yc)
        free = self.is_free(np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(resolution, resolution)
        return x_edges, y_edges, free

    def coverage(self, xy: np.ndarray, resolution: int = 50) -> tuple[float, np.ndarray]:
        """Fraction of free grid cells holding at least one point of ``xy``, and the visit counts.

        :return: (visited fraction of the free area, counts of shape (resolution, resolution) indexed [iy, ix])
        """
        x_edges, y_edges, free = self.grid(resolution)
        counts, _, _ = np.histogram2d(xy[:, 1], xy[:, 0], bins=[y_edges, x_edges])
        visited = (counts > 0) & free
        return float(visited.sum() / max(free.sum(), 1)), counts

    def geodesic(self, sources: np.ndarray, targets: np.ndarray, resolution: int = 100) -> np.ndarray:
        """Shortest free-space path lengths between paired points, shape (N,), on a grid graph.

        Dijkstra over the free cells of a ``resolution`` x ``resolution`` grid (8-connected,
        diagonal moves only between free orthogonal neighbours); accurate to about a cell width.
        Points in a cell whose centre is blocked (next to a wall) snap to the nearest free cell.
        Unreachable pairs get inf.
        """
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        x_edges, y_edges, free = self.grid(resolution)
        dx, dy = x_edges[1] - x_edges[0], y_edges[1] - y_edges[0]
        ids = -np.ones(free.shape, dtype=np.int64)
        ids[free] = np.arange(free.sum())
        height, width = free.shape
        iy, ix = np.nonzero(free)
        rows, cols, weights = [], [], []
        for oy, ox in ((0, 1), (1, 0), (1, 1), (1, -1)):
            jy, jx = iy + oy, ix + ox
            inside = (jy < height) & (jx >= 0) & (jx < width)
            ay, ax, by, bx = iy[inside], ix[inside], jy[inside], jx[inside]
            ok = free[by, bx]
            if ox and oy:  # no corner cutting
                ok &= free[ay + oy, ax] & free[ay, ax + ox]
            rows.append(ids[ay[ok], ax[ok]])
            cols.append(ids[by[ok], bx[ok]])
            weights.append(np.full(int(ok.sum()), np.hypot(ox * dx, oy * dy)))
        n = int(free.sum())
        r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
        graph = coo_matrix((np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r]))), shape=(n, n))

        centers = np.stack([0.5 * (x_edges[ix] + x_edges[ix + 1]), 0.5 * (y_edges[iy] + y_edges[iy + 1])], 1)

        def cell(xy: np.ndarray) -> np.ndarray:
            """Grid node of each point: its own cell, or the nearest free cell next to a wall."""
            xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
            cx = np.clip(np.searchsorted(x_edges, xy[:, 0]) - 1, 0, resolution - 1)
            cy = np.clip(np.searchsorted(y_edges, xy[:, 1]) - 1, 0, resolution - 1)
            node = ids[cy, cx]
            off = node < 0
            if off.any():
                node[off] = np.argmin(((xy[off, None, :] - centers[None]) ** 2).sum(-1), axis=1)
            return node

        src, dst = cell(sources), cell(targets)
        unique, inverse = np.unique(src, return_inverse=True)
        dist = dijkstra(graph.tocsr(), indices=unique)
        return dist[inverse, dst]
