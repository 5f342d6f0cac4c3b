"""The minpath, data-graph and temporal-distance feature learners on a corridor with a wall, the
expectile regression on a chain, the shared cell graph, and SCTD3(features="graph" / "temporal") end to end."""

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch
from scipy.stats import spearmanr

from sb3_sc import SCTD3, HierarchicalSC, OfflineDataset
from sb3_sc.common.buffers import OfflineReplayBuffer
from sb3_sc.common.cells import latent_cells
from sb3_sc.common.sampler import TransitionSampler
from sb3_sc.features import FeatureContext, GraphEncoder, MinpathEncoder, TemporalEncoder
from sb3_sc.planning import TransitionGraph

SPACING = 0.05  # one step between neighbouring corridor points
TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
MAZE = "SC/point_mass_maze-v0"


def u_corridor() -> np.ndarray:
    """(46, 2) points one step apart along a U: a lower arm from (0, 0) to (1, 0), up to (1, 0.25), and an
    upper arm back to (0, 0.25). The arms are 0.25 apart across the wall between them: the last point is
    as near the first as the sixth is, but 45 steps away along the corridor instead of 5."""
    lower = np.stack([np.arange(21) * SPACING, np.zeros(21)], 1)
    side = np.stack([np.ones(4), np.arange(1, 5) * SPACING], 1)
    upper = np.stack([1 - np.arange(21) * SPACING, np.full(21, 0.25)], 1)
    return np.concatenate([lower, side, upper])


def corridor_sampler(points: np.ndarray, episodes: int = 8, length: int = 400, seed: int = 0,
                     speed: bool = False) -> TransitionSampler:
    """Random walks (one step either way) along the corridor, as a sampler over an ExORL-shaped dataset;
    ``speed``: each state gets a third coordinate, uniform in [-1, 1] at every step (a speed the place
    does not depend on)."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(episodes):
        k = [int(rng.integers(len(points)))]
        for _ in range(length):
            k.append(int(np.clip(k[-1] + rng.choice([-1, 1]), 0, len(points) - 1)))
        rows.append(points[k])
    obs = np.concatenate(rows).astype(np.float32)
    if speed:
        obs = np.concatenate([obs, rng.uniform(-1, 1, (len(obs), 1)).astype(np.float32)], 1)
    data = OfflineDataset(obs, np.zeros((len(obs), 1), np.float32), np.ones(len(obs), np.float32), obs,
                          np.full(episodes, length))
    space = gym.spaces.Box(-np.inf, np.inf, obs.shape[1:], np.float32)
    buffer = OfflineReplayBuffer(data, space, gym.spaces.Box(-1, 1, (1,), np.float32), device="cpu")
    return TransitionSampler(buffer, seed=seed)


class StepReacher:
    """A stand-in goal reacher whose step count is ``metric`` / SPACING, one way or both."""

    def __init__(self, metric):
        self.metric = metric

    def one_way_steps(self, obs: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        return self.metric(obs, goals) / SPACING

    distance = one_way_steps


def euclidean(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.linalg.vector_norm(a - b, dim=-1)


def along_corridor(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Path length along the U: the arc-length coordinate of each point, differenced."""
    def arc(p):
        lower = p[:, 1] < 0.01
        upper = p[:, 1] > 0.24
        return torch.where(lower, p[:, 0], torch.where(upper, 1.25 + (1 - p[:, 0]), 1 + p[:, 1]))
    return (arc(a) - arc(b)).abs()


def train(encoder, reacher, sampler, steps: int = 800) -> None:
    torch.manual_seed(0)
    for _ in range(steps):
        encoder.train_step(sampler.sample(64), FeatureContext(reacher, sampler))  # a graph rebuilds when due


def check_knows_the_wall(encoder) -> None:
    points = torch.as_tensor(u_corridor(), dtype=torch.float32)
    with torch.no_grad():
        d = torch.linalg.vector_norm(encoder(points) - encoder(points[:1]), dim=-1).numpy()
    assert spearmanr(d, np.arange(len(points))).statistic > 0.95, "distances grow along the corridor"
    across, beside = d[-1], d[5]  # both 0.25 from the start: across the wall, and along the lower arm
    assert across > 3 * beside, (across, beside)


@pytest.mark.parametrize("learner", ["minpath", "graph", "temporal"])
def test_each_learner_knows_the_wall_of_a_corridor(learner):
    """The minpath encoder learns the wall from a goal reacher that knows it; the graph encoder learns it
    from the data's transitions, with a goal reacher that is trusted over one edge and knows no wall; the
    temporal encoder from the data's trajectories alone (no goal reacher)."""
    torch.manual_seed(0)
    sampler = corridor_sampler(u_corridor())
    encoder: MinpathEncoder | TemporalEncoder
    if learner == "minpath":
        encoder, reacher = MinpathEncoder(2, 8, 64, 1e-3), StepReacher(along_corridor)
    elif learner == "graph":
        encoder = GraphEncoder(2, 8, 64, 1e-3, n_cells=200, graph_start=0, rebuild_every=500, min_count=1)
        reacher = StepReacher(euclidean)
    else:  # a faster target than HILP's 0.005, for 800 steps
        encoder, reacher = TemporalEncoder(2, 8, 64, 1e-3, gamma=0.99, expectile=0.9, tau=0.05), None
    train(encoder, reacher, sampler)
    check_knows_the_wall(encoder)


def test_temporal_latent_in_goal_space_knows_the_wall_whatever_the_speed():
    """goal_dims=[0, 1] on the corridor with a random speed coordinate: the latent reads (x, y) only, so
    a state's speed does not move it, and its distances still follow the corridor."""
    torch.manual_seed(0)
    encoder = TemporalEncoder(3, 8, 64, 1e-3, gamma=0.99, expectile=0.9, tau=0.05, goal_dims=[0, 1])
    train(encoder, None, corridor_sampler(u_corridor(), speed=True))
    check_knows_the_wall(encoder)  # fed (x, y) points: the latent never reads a third coordinate
    place = torch.as_tensor(u_corridor()[:5], dtype=torch.float32)
    slow, fast = (torch.cat([place, torch.full((5, 1), v)], 1) for v in (0.0, 0.9))
    with torch.no_grad():
        torch.testing.assert_close(encoder(slow), encoder(fast))
    for bad in ([], [0, 0], [3]):
        with pytest.raises(ValueError, match="goal_dims must be distinct observation coordinates"):
            TemporalEncoder(3, goal_dims=bad)


def chain_sampler(n: int) -> TransitionSampler:
    """n one-hot states in a line, walked end to end both ways (4 episodes each way)."""
    eye = np.eye(n, dtype=np.float32)
    obs = np.concatenate([eye, eye[::-1]] * 4)
    data = OfflineDataset(obs, np.zeros((len(obs), 1), np.float32), np.ones(len(obs), np.float32), obs,
                          np.full(8, n - 1))
    space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
    return TransitionSampler(OfflineReplayBuffer(data, space, gym.spaces.Box(-1, 1, (1,), np.float32), device="cpu"),
                             future=0.8, seed=0)


def test_expectile_regression_on_a_chain_converges_to_the_step_count():
    """Every pair of a 6-state chain: the temporal latent, read as steps, is the chain's step count. The
    data holds both directions from every state, so only an upper expectile takes the shorter one: at
    tau = 0.5 the regression is the mean over the data's continuations, and too long."""
    n = 6
    states = torch.eye(n)
    true_steps = np.abs(np.arange(n)[:, None] - np.arange(n)[None])
    errors = {}
    for expectile in (0.9, 0.5):
        torch.manual_seed(0)
        sampler = chain_sampler(n)
        encoder = TemporalEncoder(n, 8, 32, 1e-3, gamma=0.9, expectile=expectile, tau=0.05)
        for _ in range(700):
            logs = encoder.train_step(sampler.sample(128), FeatureContext())
        assert set(logs) == {"latent_loss", "temporal_distance"}
        steps = encoder.steps(states.repeat_interleave(n, 0), states.repeat(n, 1)).reshape(n, n).numpy()
        errors[expectile] = np.abs(steps - true_steps).max()
    assert errors[0.9] < 0.35, errors
    assert errors[0.5] > 1.0, errors
    encoder.nets[0] = torch.nn.Identity()  # latent distances 1, 10, 20 at gamma 0.9: 1 step, then the horizon
    far = encoder.steps(torch.zeros(3, n), torch.tensor([1.0, 10.0, 20.0])[:, None] * states[:1])
    assert far[0] == pytest.approx(1.0) and torch.isinf(far[1:]).all()


def test_graph_routes_follow_the_corridor():
    """The cells' route lengths are the corridor's step counts, though the edges' reacher knows no wall."""
    points = u_corridor()
    sampler = corridor_sampler(points)
    encoder = GraphEncoder(2, 2, 8, n_cells=len(sampler) + 1, graph_start=0, min_count=1)  # every state a seed
    encoder.net = torch.nn.Identity()  # cells of the plane itself
    encoder.rebuild(sampler, StepReacher(euclidean))
    table = encoder._table
    assert table is not None
    d = table.distance(torch.as_tensor(points[:1], dtype=torch.float32).expand(len(points), 2),
                       torch.as_tensor(points, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(d, np.arange(len(points)), atol=1e-3)


def test_latent_cells_and_all_pairs_distances():
    states = u_corridor().astype(np.float32)
    transitions = np.stack([np.arange(45), np.arange(1, 46)])  # one walk along the corridor, and back
    transitions = np.concatenate([transitions, transitions[::-1]], 1)
    cells = latent_cells(states, torch.as_tensor(states), transitions, 46,
                         lambda a, b: np.full(len(a), 2.0), np.random.default_rng(0), min_count=1)
    np.testing.assert_array_equal(np.sort(cells.member), np.arange(46))  # one state per cell
    routes = cells.graph.distances()
    first, last = cells.member[0], cells.member[-1]
    assert routes[first, last] == routes[last, first] == 90  # 45 edges of 2 steps each
    assert np.all(np.diag(routes) == 0)
    lone = TransitionGraph(3, np.array([0]), np.array([1]), np.array([1.0])).distances()
    assert np.isinf(lone[1, 0]) and np.isinf(lone[0, 2])
    with pytest.raises(ValueError, match="transitions must have shape"):
        latent_cells(states, torch.as_tensor(states), transitions[0], 5, lambda a, b: a[:, 0],
                     np.random.default_rng(0))


def test_sctd3_with_graph_features_learns_saves_and_resumes(maze_dataset, tmp_path):
    maze_dataset.save(tmp_path / "data")
    graph = {"n_cells": 40, "graph_start": 10, "rebuild_every": 10, "max_transitions": 500}
    model = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, features="graph", n_clusters=6, latent_dim=4,
                  batch_size=32, seed=0, features_kwargs=graph, policy_kwargs=TINY)
    model.learn(25)
    encoder = model.policy.encoder
    assert isinstance(encoder, GraphEncoder) and encoder._table is not None and int(encoder.updates) == 25
    assert "latent_loss" in model._last_logs and "psi_loss" in model._last_logs
    assert np.isfinite(model.distance(maze_dataset.observations[:5], maze_dataset.observations[5:10])).all()
    agent = HierarchicalSC(model, n_cells=20)  # the planning agent drives a graph model as a minpath one
    agent.set_goal(maze_dataset.observations[100])
    assert agent.predict(maze_dataset.observations[:2])[0].shape == (2, 2)
    model.save(tmp_path / "model")
    loaded = SCTD3.load(tmp_path / "model", env=gym.make(MAZE))
    obs = maze_dataset.observations[:50]
    np.testing.assert_array_equal(loaded.latent(obs), model.latent(obs))
    table, kept = encoder._table, loaded.policy.encoder._table  # the graph of the last rebuild, saved with it
    assert int(loaded.policy.encoder.updates) == 25 and kept is not None and not loaded.policy.encoder.rebuild_due()
    torch.testing.assert_close(kept.routes, table.routes)
    goals = torch.as_tensor(maze_dataset.observations[50:100])
    torch.testing.assert_close(kept.distance(torch.as_tensor(obs), goals), table.distance(torch.as_tensor(obs), goals))
    loaded.learn(3, reset_num_timesteps=False)
    assert loaded.policy.encoder._table is kept  # no rebuild before its step (30)
    moved = copy.deepcopy(encoder).to(torch.float64)  # a device or dtype move takes the table along
    assert moved._table.seeds.dtype == moved._table.routes.dtype == torch.float64
    assert next(moved._table.net.parameters()).dtype == torch.float64
    without_table = {k: v for k, v in model.policy.state_dict().items() if k != "encoder._extra_state"}
    loaded.policy.load_state_dict(without_table)  # a state dict saved before the table was: no graph, drawn next
    assert loaded.policy.encoder._table is None and loaded.policy.encoder.rebuild_due()


def test_sctd3_with_temporal_features_learns_without_a_goal_reacher(maze_dataset, tmp_path):
    model = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, features="temporal", n_clusters=6, latent_dim=4,
                  batch_size=32, seed=0, gamma=0.98, features_kwargs={"expectile": 0.8}, policy_kwargs=TINY)
    model.learn(20)
    encoder = model.policy.encoder
    assert isinstance(encoder, TemporalEncoder) and model.policy.goal_reacher is None
    assert (encoder.gamma, encoder.expectile) == (0.98, 0.8)  # the model's discount, the given expectile
    assert "latent_loss" in model._last_logs and "psi_loss" in model._last_logs
    obs = maze_dataset.observations[:50]
    steps = model.distance(obs[:5], obs[5:10])
    assert steps.shape == (5,) and (steps >= 0).all()
    np.testing.assert_allclose(model.distance(obs[:5], obs[:5]), 0.0, atol=1e-5)
    model.save(tmp_path / "model")
    loaded = SCTD3.load(tmp_path / "model", env=gym.make(MAZE))
    np.testing.assert_array_equal(loaded.latent(obs), model.latent(obs))
    assert loaded.policy.encoder.expectile == 0.8
    with pytest.raises(ValueError, match="HierarchicalSC needs a model with a goal reacher"):
        HierarchicalSC(model)
    with pytest.raises(ValueError, match="features='temporal' learns offline"):
        SCTD3("MlpPolicy", gym.make(MAZE), features="temporal", policy_kwargs=TINY)
    with pytest.raises(ValueError, match="expectile must be in"):
        TemporalEncoder(4, expectile=1.0)
    with pytest.raises(ValueError, match="features_kwargs has no key 'expectile' for features='minpath'"):
        SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, features_kwargs={"expectile": 0.8},
              policy_kwargs=TINY)


def test_temporal_latent_with_a_goal_reacher_drives_the_planning_agent(maze_dataset, tmp_path):
    """goal_reacher_kwargs with a temporal latent: the latent is the temporal one (no reacher feeds it), the
    reacher trains beside it (its TD3 logs), and the planning agent cuts its cells in that latent and drives with it."""
    model = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, features="temporal", n_clusters=6,
                  latent_dim=4, batch_size=32, seed=0, goal_reacher_kwargs={"goal_mix": (0.2, 0.5, 0.3)},
                  policy_kwargs=TINY)
    model.learn(20)
    assert isinstance(model.policy.encoder, TemporalEncoder) and model.policy.goal_reacher is not None
    assert {"latent_loss", "goal_q_loss", "psi_loss"} <= set(model._last_logs), sorted(model._last_logs)
    obs = maze_dataset.observations[:50]
    np.testing.assert_allclose(model.distance(obs[:5], obs[:5]), 0.0, atol=1e-5)  # the latent's, in steps
    agent = HierarchicalSC(model, n_cells=40)
    agent.set_goal(obs[40])
    assert agent.predict(obs[:3], episode_start=np.ones(3, bool))[0].shape == (3, 2)
    model.save(tmp_path / "model")
    loaded = SCTD3.load(tmp_path / "model", dataset=maze_dataset)
    assert loaded.goal_reacher_kwargs is not None and loaded.policy.goal_reacher is not None
    goal_obs = np.concatenate([obs[:5], obs[5:10]], 1)
    np.testing.assert_array_equal(loaded.policy.goal_reacher.actor(torch.as_tensor(goal_obs)).detach().numpy(),
                                  model.policy.goal_reacher.actor(torch.as_tensor(goal_obs)).detach().numpy())
    with pytest.warns(FutureWarning, match=r"with_goal_reacher=True\) is deprecated: pass goal_reacher_kwargs"):
        old = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, features="temporal", with_goal_reacher=True,
                    n_clusters=6, latent_dim=4, batch_size=32, policy_kwargs=TINY)
    assert old.policy.goal_reacher is not None


def test_graph_features_reject_bad_arguments(maze_dataset):
    with pytest.raises(ValueError, match="n_cells must be >= 1"):
        GraphEncoder(4, n_cells=0)
    with pytest.raises(ValueError, match="graph_start must be >= 0"):
        GraphEncoder(4, graph_start=-1)
    with pytest.raises(ValueError, match="features_kwargs has no key 'n_cells' for features='minpath'"):
        SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, features="minpath", features_kwargs={"n_cells": 10},
              policy_kwargs=TINY)
    with pytest.raises(ValueError, match="features='graph' learns offline"):
        SCTD3("MlpPolicy", gym.make(MAZE), features="graph", policy_kwargs=TINY)
