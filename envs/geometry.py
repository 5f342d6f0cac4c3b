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
