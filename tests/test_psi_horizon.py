"""The route that benchmarks/studies/psi_horizon.py scores psi against: the descent of the geodesic field."""

import sys
from pathlib import Path

import numpy as np

from sc_envs import point_mass_maze
from sc_envs.geometry import Box2D, MazeGeometry

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "studies"))
from psi_horizon import route_directions


def test_route_heads_straight_for_the_target_in_open_space():
    graph = MazeGeometry(bounds=Box2D(-1.0, 1.0, -1.0, 1.0), obstacles=()).grid_graph(100)
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.9, 0.9, (200, 2))
    target = np.array([0.3, -0.2])
    distance, route = route_directions(graph, target, xy)
    far = np.linalg.norm(xy - target, axis=1) > 0.3
    straight = (target - xy) / np.linalg.norm(target - xy, axis=1, keepdims=True)
    cosine = (route * straight).sum(1)
    # one of 8 moves, a diagonal wherever both coordinates must close: within 45 degrees of straight
    assert np.all(cosine[far] > np.cos(np.pi / 4) - 0.05)
    assert cosine[far].mean() > 0.9
    assert np.allclose(distance[far], np.linalg.norm(xy - target, axis=1)[far], rtol=0.1, atol=0.06)


def test_route_goes_round_the_maze_wall():
    graph = point_mass_maze.GEOMETRY.grid_graph(100)
    start = np.array([[-0.08, 0.08]])  # the top-left room, beside the wall's upper arm
    target = np.array([0.08, 0.08])  # straight across that arm, in the top-right room
    distance, route = route_directions(graph, target, start)
    assert distance[0] > 1.5 * np.linalg.norm(start[0] - target)  # round the wall, not through it
    assert route[0] @ np.array([0.0, 1.0]) > 0.7  # up, round the arm's end, not across into the wall
    assert np.isclose(np.linalg.norm(route[0]), 1.0)
