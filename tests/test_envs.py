"""The SC/* environments: shapes, checker, resets, and batched rewards against independent references."""

import os
import platform
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # as sc_envs does, since dm_control is imported here first

import gymnasium as gym
import numpy as np
import pytest
from dm_control import suite
from gymnasium.utils.env_checker import check_env

import sc_envs
from sc_envs import point_mass_maze, pointmaze

ALL_DOMAINS = list(sc_envs.DOMAINS)
DMC_TASKS = [(d, t) for d in ("walker", "cheetah", "quadruped") for t in sc_envs.tasks(d)]
# URLB tasks that stock dm_control also defines (the others are URLB's own subclasses)
STOCK = {("walker", "stand"), ("walker", "walk"), ("walker", "run"), ("cheetah", "run"), ("quadruped", "walk"),
         ("quadruped", "run")}


def rollout(env: gym.Env, n: int, seed: int = 0, reset: bool = True):
    """n random steps (after a seeded reset unless ``reset=False``): actions, rewards, physics, observations."""
    observations = [env.reset(seed=seed)[0]] if reset else []
    rng = np.random.default_rng(seed)
    actions, rewards, physics = [], [], []
    for _ in range(n):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, _, _, info = env.step(a)
        actions.append(a)
        rewards.append(r)
        physics.append(info["physics"])
        observations.append(obs)
    return np.array(actions), np.array(rewards), np.array(physics), np.array(observations)


def tol_gaussian(d, bound, margin):
    """dm_control gaussian tolerance at value_at_margin 0.1: 10^(-((d-bound)/margin)^2)."""
    return np.where(d <= bound, 1.0, 10.0 ** (-(((d - bound) / margin) ** 2)))


@pytest.mark.parametrize("domain", ALL_DOMAINS)
def test_env_shapes_and_checker(domain):
    spec = sc_envs.DOMAINS[domain]
    env = gym.make(spec.env_id)
    obs, info = env.reset(seed=0)
    assert obs.shape == (spec.obs_dim,) and obs.dtype == np.float32
    assert info["physics"].shape == (spec.state_dim,)
    assert env.action_space.shape == (spec.action_dim,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert env.spec.max_episode_steps == spec.episode_steps
    _, r, _, _, _ = env.step(env.action_space.sample())
    assert r == 0.0, "an env made without task= is reward-free"
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("domain", ["point_mass_maze", "cheetah"])
def test_episode_length(domain):
    env = gym.make(sc_envs.env_id(domain), task=sc_envs.tasks(domain)[0])
    env.reset(seed=1)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        done = terminated or truncated
    assert steps == 1000 and truncated and not terminated


def test_maze_resets():
    env = gym.make("SC/point_mass_maze-v0")
    starts = np.array([env.reset(seed=s)[0][:2] for s in range(50)])
    assert np.all((starts[:, 0] >= -0.29) & (starts[:, 0] <= -0.15) & (starts[:, 1] >= 0.15) & (starts[:, 1] <= 0.29))
    uniform = np.array([env.reset(seed=s, options={"reset": "uniform"})[0][:2] for s in range(400)])
    assert point_mass_maze.GEOMETRY.is_free(uniform).all()
    rooms = {(bool(x > 0), bool(y > 0)) for x, y in uniform}
    assert len(rooms) == 4, "uniform starts reach all four rooms"
    np.testing.assert_array_equal(env.reset(seed=3)[0], env.reset(seed=3)[0])
    with pytest.raises(ValueError, match="reset"):
        gym.make("SC/walker-v0", reset="uniform")


def test_maze_names_and_goals():
    assert sc_envs.tasks("point_mass_maze")[:4] == ("reach_top_left", "reach_top_right", "reach_bottom_left",
                                                    "reach_bottom_right")
    goals = point_mass_maze.EVAL_GOALS
    assert list(goals) == [f"goal_{i:02d}" for i in range(20)]
    assert goals["goal_00"] == (-0.15, 0.15) and goals["goal_06"] == (0.22, 0.22)
    assert goals["goal_13"] == (-0.22, -0.08) and goals["goal_19"] == (0.08, -0.22)


@pytest.mark.parametrize("task", point_mass_maze.TASKS)
def test_maze_reward_fn_matches_step_reward(task):
    """Relabelled reward = the step reward's distance term; step reward = distance term x control term."""
    env = gym.make("SC/point_mass_maze-v0", task=task)
    env.reset(seed=0)
    target = np.array(point_mass_maze.task_target(task))
    env.unwrapped.physics.set_state(np.array([*(target + np.array([0.02, -0.01])), 0.0, 0.0]))  # start near the target
    actions, rewards, physics, _ = rollout(env, 60, reset=False)
    relabelled = sc_envs.reward_fn("point_mass_maze", task)(physics)
    dist = np.linalg.norm(physics[:, :2] - target, axis=1)
    if task.startswith("reach"):
        near = tol_gaussian(dist, 0.015, 0.015)
        control = (np.mean(1 - actions.astype(np.float64) ** 2, axis=1) + 4) / 5
        np.testing.assert_allclose(rewards, near * control, atol=1e-6)
        np.testing.assert_allclose(relabelled, near, atol=1e-6)
    else:
        expected = tol_gaussian(dist, 0.03, 0.03)
        np.testing.assert_allclose(rewards, expected, atol=1e-6)
        np.testing.assert_allclose(relabelled, expected, atol=1e-6)
    assert rewards.max() > 0.1, "the rollout must actually collect reward to test anything"


@pytest.mark.parametrize(("domain", "task"), DMC_TASKS)
def test_dmc_reward_fn_matches_step_reward(domain, task):
    env = gym.make(sc_envs.env_id(domain), task=task)
    actions, rewards, physics, observations = rollout(env, 150)
    relabelled = sc_envs.reward_fn(domain, task)(physics)
    np.testing.assert_allclose(relabelled, rewards, atol=1e-6)
    assert np.ptp(rewards) > 0 or task in ("run", "flip", "jump"), "reward should vary along a rollout"
    if (domain, task) in STOCK:
        dm = suite.load(domain, task, task_kwargs={"random": 0}, environment_kwargs={"flat_observation": True})
        ts = dm.reset()
        np.testing.assert_allclose(ts.observation["observations"], observations[0], atol=1e-6)
        spec = dm.action_spec()
        dm_rewards = []
        for a in actions:  # URLB action_scale: [-1, 1] onto ctrlrange
            a = a.astype(np.float64)
            dm_rewards.append(dm.step(spec.minimum + (a + 1) / 2 * (spec.maximum - spec.minimum)).reward)
        np.testing.assert_allclose(rewards, dm_rewards, atol=1e-9)


def test_walker_flip_formula():
    """walker_flip from the URLB formula on dm_control quantities: stand * (5 clip(L/5, 0, 1) + 1) / 6."""
    env = gym.make("SC/walker-v0", task="flip")
    _, rewards, physics, _ = rollout(env, 100)
    phys = env.unwrapped.physics
    expected = []
    for state in physics:
        with phys.reset_context():
            phys.set_state(state)
        h, up = phys.named.data.xpos["torso", "z"], phys.named.data.xmat["torso", "zz"]
        spin = phys.named.data.subtree_angmom["torso"][1]
        standing = 1.0 if h >= 1.2 else 10 ** (-(((1.2 - h) / 0.6) ** 2))
        stand = (3 * standing + (1 + up) / 2) / 4
        expected.append(stand * (5 * np.clip(spin / 5, 0, 1) + 1) / 6)
    np.testing.assert_allclose(rewards, expected, atol=1e-6)


def test_quadruped_action_scale():
    env = gym.make("SC/quadruped-v0")
    env.reset(seed=0)
    env.step(np.ones(12, np.float32))
    ctrl = env.unwrapped.physics.data.ctrl
    np.testing.assert_allclose(ctrl, env.unwrapped.physics.model.actuator_ctrlrange[:, 1])


def test_quadruped_matches_stock_dm_control():
    """The BLAS-free reset and toe positions are dm_control's quadruped up to rounding."""
    from sc_envs import dmc

    ours = dmc.load("quadruped", "walk", random=3)
    stock = suite.load("quadruped", "walk", task_kwargs={"random": 3}, environment_kwargs={"flat_observation": True})
    np.testing.assert_allclose(ours.reset().observation["observations"], stock.reset().observation["observations"],
                               atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.uniform(-1, 1, 12)
        np.testing.assert_allclose(ours.step(action).observation["observations"],
                                   stock.step(action).observation["observations"], atol=1e-9)


QUADRUPED_DIGEST = """
import gymnasium as gym, hashlib, numpy as np, sc_envs
env, rng, h = gym.make("SC/quadruped-v0"), np.random.default_rng(0), hashlib.sha256()
for episode in range(3):
    h.update(env.reset(seed=episode)[0].tobytes())
    for _ in range(50):
        h.update(env.step(rng.uniform(-1, 1, 12).astype(np.float32))[0].tobytes())
print(h.hexdigest())
"""


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="OpenBLAS core types are x86 names")
def test_quadruped_rollout_is_the_same_whatever_blas_kernel():
    """A seeded quadruped rollout does not depend on the CPU: OpenBLAS's SSE3 and AVX2 kernels give the same
    bits (dm_control's own reset and toe positions go through BLAS and did not)."""
    digests = {subprocess.run([sys.executable, "-c", QUADRUPED_DIGEST], capture_output=True, text=True, check=True,
                              env={**os.environ, "OPENBLAS_CORETYPE": core}).stdout.strip()
               for core in ("Prescott", "Haswell")}
    assert len(digests) == 1


@pytest.mark.parametrize("map_name", list(pointmaze.MAPS))
def test_pointmaze_rewards(map_name):
    domain = f"pointmaze-{map_name}"
    task = sc_envs.tasks(domain)[0]
    env = gym.make(sc_envs.env_id(domain), task=task)
    env.reset(seed=0)
    maze = env.unwrapped._maze
    row, col = pointmaze.free_cells(map_name)[0]
    goal = maze.maze.cell_rowcol_to_xy(np.array([row, col]))  # gymnasium-robotics' own cell centre
    states = np.concatenate([goal + np.random.default_rng(0).uniform(-0.6, 0.6, (500, 2)), np.zeros((500, 2))], 1)
    expected = maze.compute_reward(states[:, :2], np.tile(goal, (500, 1)), {})  # sparse: dist <= 0.45
    np.testing.assert_array_equal(sc_envs.reward_fn(domain, task)(states), expected)
    _, rewards, physics, _ = rollout(env, 100)
    np.testing.assert_array_equal(sc_envs.reward_fn(domain, task)(physics), rewards)
    free = pointmaze.geometry(map_name, margin=0.05).is_free(physics[:, :2])  # soft contacts: mm penetration
    assert free.all(), "the point stays out of the walls"


def test_pointmaze_maps_are_gymnasium_robotics():
    """The layouts copied into sc_envs (so that task lists need no mujoco) are gymnasium-robotics' own."""
    from gymnasium_robotics.envs.maze import maps

    copied = [pointmaze.MAPS[name] for name in ("u", "medium", "large")]
    assert copied == [maps.U_MAZE, maps.MEDIUM_MAZE, maps.LARGE_MAZE]


def test_unknown_names_raise():
    with pytest.raises(ValueError, match="Unknown walker task 'fly'"):
        sc_envs.reward_fn("walker", "fly")
    with pytest.raises(ValueError, match="Unknown point_mass_maze task"):
        gym.make("SC/point_mass_maze-v0", task="reach_middle")
    with pytest.raises(ValueError, match="Unknown domain"):
        sc_envs.tasks("hopper")
    with pytest.raises(ValueError, match="shape"):
        sc_envs.reward_fn("walker", "stand")(np.zeros((3, 4)))


def test_maze_geodesic_distances():
    g = point_mass_maze.GEOMETRY
    a = np.array([[-0.15, 0.15]] * 4)
    b = np.array([[-0.15, 0.15], [-0.05, 0.15], [0.15, 0.15], [0.15, -0.15]])
    d = g.geodesic(a, b)
    assert d[0] == 0 and d[1] == pytest.approx(0.1, abs=0.01), "straight line inside a room"
    assert d[2] > 0.3 + 0.02, "around the wall, longer than the straight line"
    assert d[3] > d[2] > d[1], "the opposite room is the farthest"


def test_success_fn():
    ok = sc_envs.success_fn("point_mass_maze", "goal_00")
    assert ok(np.array([[-0.15, 0.17, 0, 0], [-0.15, 0.19, 0, 0]])).tolist() == [True, False]
    assert sc_envs.success_fn("walker", "run") is None
