"""The reward-approximation study: fits, the Theorem 1 bound, grid geodesics, reward families and the command."""

import json

import gymnasium as gym
import numpy as np
import pytest

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.cli import main
from sb3_sc.experiments.reward_mse import (
    FAMILIES,
    FAMILY_DRAWS,
    Maze,
    assign,
    cluster_fit,
    kmeans,
    linear_fit,
    lipschitz_constant,
    theorem1_bound,
    wall_sources,
)
from sc_envs.geometry import Box2D, MazeGeometry

# two rooms [0, 1] x [0, 2] and [1, 2] x [0, 2], a wall at x = 1 open above y = 1.6
TWO_ROOMS = MazeGeometry(Box2D(0.0, 2.0, 0.0, 2.0), (Box2D(0.95, 1.05, 0.0, 1.6),))


def blobs(rng: np.random.Generator, k: int = 4, n: int = 50) -> tuple[np.ndarray, np.ndarray]:
    centers = rng.uniform(-10, 10, size=(k, 2))
    labels = np.repeat(np.arange(k), n)
    return centers[labels] + 0.01 * rng.standard_normal((k * n, 2)), labels


def test_one_hot_linear_reward_is_fit_exactly(rng):
    points, truth = blobs(rng)
    labels = assign(points, kmeans(points, 4, seed=0))
    assert len(np.unique(labels)) == 4 and all(len(np.unique(truth[labels == c])) == 1 for c in range(4))
    rewards = rng.standard_normal((3, 4))[:, truth]  # r = phi(s).w for the true one-hot clusters
    assert np.abs(cluster_fit(labels, rewards) - rewards).max() < 1e-12
    assert np.abs(linear_fit(np.eye(4)[labels], rewards) - rewards).max() < 1e-9
    coarse = assign(points, kmeans(points, 2, seed=0))  # fewer clusters cannot fit it
    assert ((cluster_fit(coarse, rewards) - rewards) ** 2).mean() > 1e-3


def test_geodesic_exceeds_euclidean_across_the_wall_only():
    a, b = np.array([[0.5, 0.4]]), np.array([[1.5, 0.4]])  # either side of the wall
    across = TWO_ROOMS.geodesic(a, b)[0]
    shortest = 2 * np.hypot(0.45, 1.2) + 0.1  # up to the wall's top corner, over it, down
    assert across > 2.5 * np.linalg.norm(a - b)
    assert shortest - 0.05 <= across <= 1.12 * shortest  # 8-connected paths: up to 8.2% long, and cell snapping
    c, d = np.array([[0.2, 1.0]]), np.array([[0.7, 1.0]])  # beside each other in one room
    assert TWO_ROOMS.geodesic(c, d)[0] == pytest.approx(0.5, abs=0.02)
    graph = TWO_ROOMS.grid_graph(40)
    path = graph.path(int(graph.node(a)[0]), int(graph.node(b)[0]))
    assert (graph.centers[path, 1] > 1.6).any()  # the shortest path goes over the wall
    assert TWO_ROOMS.wall_distance(np.array([[0.5, 0.5], [0.9, 0.5], [1.0, 1.8]])) == pytest.approx([0.45, 0.05, 0.2])


def test_theorem1_bound_holds(rng):
    graph = TWO_ROOMS.grid_graph(12)
    delta = graph.distances(np.arange(len(graph.centers)))
    xy = graph.centers
    rewards = np.stack([np.sin(3 * xy[:, 0]) + xy[:, 1], np.exp(-(delta[0] / 0.5) ** 2), rng.uniform(size=len(xy))])
    for d in (2, 5, 20):
        labels = assign(xy, kmeans(xy, d, seed=1))
        sse = ((rewards - cluster_fit(labels, rewards)) ** 2).sum(1)
        bound = theorem1_bound(labels, rewards, delta)
        assert (bound >= sse).all() and (sse > 0).all()
    k = lipschitz_constant(rewards, delta)
    i, j = rng.integers(len(xy), size=(2, 200))
    off = i != j
    assert ((rewards[:, i[off]] - rewards[:, j[off]]) ** 2 <= k[:, None] * delta[i[off], j[off]] + 1e-12).all()


def test_reward_families_on_both_maze_kinds(rng):
    for domain in ("point_mass_maze", "pointmaze-large"):
        maze = Maze.of(domain, resolution=60)
        xy = maze.geometry.sample_free(rng, 200)
        for family in FAMILIES:
            rewards = FAMILY_DRAWS[family](maze, rng, 3)
            values = np.stack([r(xy) for r in rewards])
            assert values.shape == (len(rewards), 200) and np.isfinite(values).all(), (domain, family)
            assert values.std(1).min() > 0, (domain, family)
        near = maze.geometry.wall_distance(wall_sources(maze, rng, 50)) / maze.scale
        assert ((near >= 0.02) & (near <= 0.06)).all()
    four_room = Maze.of("point_mass_maze", resolution=60)
    goals = np.stack([r(four_room.goals) for r in FAMILY_DRAWS["goal"](four_room, rng, 20)])
    assert goals.shape == (20, 20) and (np.diag(goals) == 1).all()  # the 20 goals, each its own reward's top


def test_reward_mse_command_on_a_tiny_model(maze_dataset, tmp_path, capsys):
    maze_dataset.save(tmp_path / "data")
    data = OfflineDataset.load(tmp_path / "data")
    model = SCTD3("MlpPolicy", gym.make("SC/point_mass_maze-v0"), dataset=data, latent_dim=4, batch_size=32, seed=0,
                  n_clusters=4, policy_kwargs={"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32})
    model.learn(20)
    model.save(tmp_path / "model.zip")
    out = tmp_path / "results"
    assert main(["experiment", "reward-mse", "--env", "SC/point_mass_maze-v0", "--model", str(tmp_path / "model.zip"),
                 "--dataset", str(tmp_path / "data"), "--d", "3", "6", "--seed", "0", "--draws", "2", "--grid", "12",
                 "--states", "300", "--fit-states", "300", "--laplacian-steps", "5", "--out", str(out)]) == 0
    result = json.loads((out / "reward_mse.json").read_text())
    assert len(result["rows"]) == len(FAMILIES) * (3 * 2 + 1) * 2  # (3 feature sets x 2 d + the model's) x 2 sets
    assert result["command"].startswith("sb3-sc experiment reward-mse --env SC/point_mass_maze-v0 --d 3 6")
    assert {r["d"] for r in result["rows"] if r["features"] == "model"} == {4}
    grid_clusters = [r for r in result["rows"] if r["states"] == "grid" and r["features"] != "laplacian"]
    assert all(r["bound_holds"] == 1.0 for r in grid_clusters)
    assert "| wall_gauss | sc |" in (out / "reward_mse.md").read_text()
    assert (out / "reward_mse.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    # usage errors: exit status 2 and one line naming the model and the domain, no traceback
    assert main(["experiment", "reward-mse", "--env", "SC/walker-v0", "--model", str(tmp_path / "model.zip"),
                 "--dataset", str(tmp_path / "data")]) == 2
    assert "not SC/walker-v0" in capsys.readouterr().err
    assert main(["experiment", "reward-mse", "--model", str(tmp_path / "model.zip"),
                 "--hyperparams", "features:graph"]) == 2
    assert "--hyperparams configures the model trained without --model" in capsys.readouterr().err
