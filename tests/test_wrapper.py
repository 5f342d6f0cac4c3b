"""The Gymnasium wrappers (TaskConditionedObservation, ClusterRewardWrapper, ZeroShotWrapper), foreign-env data and the
goal-env example."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_sc import (
    FBTD3,
    SCTD3,
    ClusterRewardWrapper,
    GoalTD3,
    OfflineDataset,
    TaskConditionedObservation,
    ZeroShotWrapper,
)

TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
MAZE = "SC/point_mass_maze-v0"
GOAL_POINT = "SCTest/GoalPoint-v0"  # registered by conftest.py
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model(maze_dataset: OfflineDataset) -> SCTD3:
    model = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, n_clusters=8, latent_dim=4, batch_size=64, seed=0,
                  policy_kwargs=TINY)
    model.learn(30)
    return model


def check_both(env: gym.Env) -> None:
    """Gymnasium's and SB3's checkers (warnings allowed, errors not)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env)


@pytest.mark.parametrize("make", [
    lambda m: TaskConditionedObservation(gym.make(MAZE), 8),
    lambda m: TaskConditionedObservation(gym.make(MAZE), 8, task=np.ones(8)),
    lambda m: ClusterRewardWrapper(gym.make(MAZE, task="goal_07"), m),
    lambda m: ClusterRewardWrapper(gym.make(MAZE), m, task=np.ones(8)),
    # online: the statistics carry over between episodes, so a repeated seeded step (the checkers' determinism
    # test) sees another count bonus; with the plain means (optimism 0) the same sample leaves w as it was
    lambda m: ZeroShotWrapper(gym.make(MAZE, task="goal_07"), m, optimism=0.0),
    lambda m: ZeroShotWrapper(gym.make(MAZE, task="goal_07"), m, reward_of=lambda s: s[:, 0]),
    lambda m: ZeroShotWrapper(gym.make(GOAL_POINT), m, online=True, optimism=0.0),
], ids=["task_obs", "task_obs_fixed", "cluster_reward", "cluster_reward_task", "zero_shot_online",
        "zero_shot_fixed", "zero_shot_dict"])
def test_wrappers_pass_both_checkers(model: SCTD3, make: Any) -> None:
    check_both(make(model))


@pytest.mark.parametrize("dict_env", [False, True])
def test_evaluate_policy_on_the_wrapped_env(model: SCTD3, dict_env: bool) -> None:
    env = ZeroShotWrapper(gym.make(GOAL_POINT) if dict_env else gym.make(MAZE, task="goal_07", max_episode_steps=200),
                          model, online=True)
    assert isinstance(env.observation_space, gym.spaces.Dict if dict_env else gym.spaces.Box)
    mean, _ = evaluate_policy(model, Monitor(env), n_eval_episodes=2 if dict_env else 1)
    assert np.isfinite(mean)
    assert env.cluster_counts.sum() == (40 if dict_env else 200)


def test_dict_observation_carries_the_task_and_hides_the_goal(model: SCTD3) -> None:
    env = ZeroShotWrapper(gym.make(GOAL_POINT), model, samples=(np.zeros((3, 4)), np.array([0.0, 1.0, 2.0])))
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal", "task"}
    np.testing.assert_array_equal(obs["task"], env.task)
    moved = {**obs, "desired_goal": obs["desired_goal"] + 5.0}  # the model does not see the goal keys
    action = model.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(action, model.predict(moved, deterministic=True)[0])
    flat = np.concatenate([obs["observation"], obs["task"]]).astype(np.float32)
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], model.predict(flat, deterministic=True)[0])


class ReplayEnv(gym.Env):
    """Steps through given (next observation, reward) samples, one per step."""

    def __init__(self, next_observations: np.ndarray, rewards: np.ndarray,
                 max_episode_steps: int | None = None) -> None:
        self.next_observations, self.rewards = next_observations, rewards
        if max_episode_steps is not None:
            self.spec = gym.envs.registration.EnvSpec("SCTest/Replay-v0", max_episode_steps=max_episode_steps)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (next_observations.shape[1],), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.i = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return self.next_observations[self.i % len(self.rewards)], {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, reward = self.next_observations[self.i], float(self.rewards[self.i])
        self.i += 1
        return obs, reward, False, self.i % 100 == 0, {}


def test_online_optimism_ends_after_an_episode_without_a_new_cluster(model: SCTD3,
                                                                     maze_dataset: OfflineDataset) -> None:
    clusters = model.cluster(maze_dataset.next_observations)
    two = np.unique(clusters)[:2]  # the other clusters: never met
    reachable = np.random.default_rng(0).permutation(np.flatnonzero(np.isin(clusters, two)))[:300]
    next_obs, rewards = maze_dataset.next_observations[reachable], (clusters[reachable] == two[0]).astype(float)
    env = ZeroShotWrapper(ReplayEnv(next_obs, rewards, max_episode_steps=100), model, optimism=0.5)
    env.reset(seed=0)
    last_new, seen = 0, 0
    for n in range(1, 301):
        *_, truncated, _ = env.step(env.action_space.sample())
        if (env.cluster_counts > 0).sum() > seen:
            last_new, seen = n, int((env.cluster_counts > 0).sum())
        assert env.exploring == (n - last_new < 100)
        if env.exploring:  # an unseen cluster is the best
            assert env.cluster_counts[int(np.argmax(env.task))] == 0
        else:  # an episode without a new cluster: the plain means
            np.testing.assert_allclose(env.task, model.infer_task(next_obs[:n], rewards[:n]), atol=1e-5)
        if truncated:
            env.reset()
    assert seen == 2 and not env.exploring


def test_online_inference_converges_to_the_offline_task(model: SCTD3, maze_dataset: OfflineDataset,
                                                        rng: np.random.Generator) -> None:
    idx = rng.choice(len(maze_dataset), 400, replace=False)
    next_obs = maze_dataset.next_observations[idx]
    rewards = rng.uniform(0, 1, 8)[model.cluster(next_obs)] + 0.1 * rng.standard_normal(400)
    env = ZeroShotWrapper(ReplayEnv(next_obs, rewards), model, optimism=0.0)  # the plain means: infer_task's
    np.testing.assert_array_equal(env.task, 0)  # no reward seen yet
    env.reset(seed=0)
    for n in range(1, 401):
        obs, *_, truncated, _ = env.step(env.action_space.sample())
        np.testing.assert_array_equal(obs[-8:], env.task)
        if truncated:  # carried over between episodes
            env.reset()
        if n in (1, 37, 100, 400):
            np.testing.assert_allclose(env.task, model.infer_task(next_obs[:n], rewards[:n]), atol=1e-5)
    np.testing.assert_array_equal(env.cluster_counts, np.bincount(model.cluster(next_obs), minlength=8))
    fixed = ZeroShotWrapper(ReplayEnv(next_obs, rewards), model, samples=(next_obs, rewards))
    np.testing.assert_allclose(env.task, fixed.task, atol=1e-5)
    env.reset_task()
    np.testing.assert_array_equal(env.task, 0)
    assert env.cluster_counts.sum() == 0


def test_reward_of_is_applied_to_the_models_dataset(model: SCTD3, maze_dataset: OfflineDataset) -> None:
    reward_of = lambda s: (s[:, 0] > 0).astype(np.float64)  # noqa: E731
    env = ZeroShotWrapper(gym.make(MAZE), model, reward_of=reward_of, n_reward_samples=len(maze_dataset))
    next_obs = maze_dataset.next_observations
    np.testing.assert_allclose(env.task, model.infer_task(next_obs, reward_of(next_obs)), atol=1e-6)
    with pytest.raises(ValueError, match="fixed"):
        env.reset_task()
    with pytest.raises(ValueError, match="no online cluster counts"):
        env.cluster_counts  # noqa: B018


class SpaceEnv(gym.Env):
    """An env with a given observation space (never stepped)."""

    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def __init__(self, observation_space: gym.Space) -> None:
        self.observation_space = observation_space


BOX4 = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)


@pytest.mark.parametrize(("space", "match"), [
    (gym.spaces.Discrete(4), "flat Box or a Dict of flat Boxes"),
    (gym.spaces.Box(-1.0, 1.0, (2, 2), np.float32), "flat Box or a Dict of flat Boxes"),
    (gym.spaces.Dict({"observation": BOX4, "image": gym.spaces.Box(0, 255, (8, 8), np.uint8)}),
     "flat Box or a Dict of flat Boxes"),
    (gym.spaces.Dict({"observation": BOX4, "task": BOX4}), "already has a 'task' key"),
    (gym.spaces.Box(-1.0, 1.0, (6,), np.float32), "dim 6 .*the model's 4"),
    (gym.spaces.Dict({"observation": BOX4, "velocity": BOX4, "desired_goal": BOX4}), "dim 8 .*the model's 4"),
], ids=["discrete", "image_box", "dict_with_image", "dict_with_task", "wrong_dim", "dict_wrong_dim"])
def test_unsupported_spaces_get_clear_errors(model: SCTD3, space: gym.Space, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ZeroShotWrapper(SpaceEnv(space), model)


def test_bad_inputs_get_clear_errors(model: SCTD3, maze_dataset: OfflineDataset) -> None:
    samples = (maze_dataset.next_observations[:10], np.zeros(10))
    with pytest.raises(ValueError, match="not both"):
        ZeroShotWrapper(gym.make(MAZE), model, samples=samples, reward_of=lambda s: s[:, 0])
    with pytest.raises(ValueError, match="pair"):
        ZeroShotWrapper(gym.make(MAZE), model, samples=(samples[0],))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="10 observations but 3 rewards"):
        ZeroShotWrapper(gym.make(MAZE), model, samples=(samples[0], np.zeros(3)))
    with pytest.raises(ValueError, match="reward function returned shape"):
        ZeroShotWrapper(gym.make(MAZE), model, reward_of=lambda s: s)


@pytest.mark.parametrize("make", [
    lambda env, data: SCTD3("MlpPolicy", env, dataset=data, clustering=None, latent_dim=4, policy_kwargs=TINY),
    lambda env, data: FBTD3("MlpPolicy", env, dataset=data, z_dim=4,
                            policy_kwargs={"hidden_dim": 32, "branch_dim": 16, "backward_hidden_dim": 32}),
    lambda env, data: GoalTD3("MlpPolicy", env, dataset=data, policy_kwargs={"hidden_dim": 32, "branch_dim": 16}),
], ids=["sf", "fb", "goal"])
def test_online_inference_is_refused_where_it_is_no_per_cluster_mean(maze_dataset: OfflineDataset, make: Any) -> None:
    env = gym.make(MAZE)
    other = make(env, maze_dataset)
    with pytest.raises(ValueError, match=r"online task inference needs a clustered SCTD3.*pass samples="):
        ZeroShotWrapper(env, other)
    samples = (maze_dataset.next_observations[:50], np.arange(50.0))
    fixed = ZeroShotWrapper(env, other, samples=samples)
    assert fixed.observation_space.shape == (4 + fixed.task_dim,)
    # the same samples: equal up to float rounding (BLAS reductions may differ between calls with 2 threads)
    np.testing.assert_allclose(fixed.task, other.infer_task(*samples), rtol=1e-5, atol=1e-6)  # GoalTD3: s'_49


def test_collect_without_physics_relabels_with_a_reward_function(tmp_path: Path) -> None:
    env = gym.make("Pendulum-v1")  # not ours: no info["physics"]
    data = OfflineDataset.collect(env, 250, seed=0, progress_bar=False)
    assert data.domain is None and data.physics_rows.shape == (252, 0) and len(data) == 250
    np.testing.assert_allclose(data.relabel(lambda s: s[:, 2]), data.next_observations[:, 2])
    with pytest.raises(ValueError, match="reward function of the next observations"):
        data.relabel("swingup")
    data.save(tmp_path / "pendulum")
    loaded = OfflineDataset.load(tmp_path / "pendulum")
    np.testing.assert_array_equal(loaded.next_observations, data.next_observations)
    assert loaded.physics_rows.shape == (252, 0)
    with pytest.raises(ValueError, match=r"flat Box observation space.*GoalObservation"):
        OfflineDataset.collect(gym.make(GOAL_POINT), 10, progress_bar=False)


def test_goal_env_example_runs_at_tiny_scale() -> None:
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "goal_env.py"), "--tiny", "--seed", "1"],
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    assert [line.split(":")[0] for line in out.stdout.splitlines()] == ["SC policy", "planning agent", "random"]
