"""Any Gymnasium env: ids resolved, Dict goal envs flattened with their achieved goals stored, the goal-env
ZeroShotWrapper (w from each episode's goal), count-based optimism online, and evaluation on any env."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_sc import SCTD3, OfflineDataset, ZeroShotWrapper
from sb3_sc.common.envs import EnvError, GoalObservation, has_goals, make_env
from sb3_sc.common.tasks import cluster_mean_task, normalize_task, optimistic_cluster_task
from sb3_sc.evaluation import evaluate_on_env, reward_parts
from sb3_sc.planning import HierarchicalSC

GOAL_POINT = "SCTest/GoalPoint-v0"  # registered by conftest.py
TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}


@pytest.fixture(scope="module")
def goal_data() -> OfflineDataset:
    return OfflineDataset.collect(make_env(GOAL_POINT), 1_000, seed=0, progress_bar=False)


@pytest.fixture(scope="module")
def goal_model(goal_data: OfflineDataset) -> SCTD3:
    model = SCTD3("MlpPolicy", make_env(GOAL_POINT), dataset=goal_data, n_clusters=6, latent_dim=4, batch_size=64,
                  seed=0, policy_kwargs=TINY)
    model.learn(30)
    return model


def test_a_dict_env_is_flattened_and_stores_its_achieved_goals(goal_data: OfflineDataset, tmp_path: Path) -> None:
    env = make_env(GOAL_POINT)
    assert isinstance(env, GoalObservation) and env.observation_space.shape == (4,)
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(obs, np.concatenate([info["physics"], info["physics"]]) * 0.1, rtol=1e-6)
    assert info["desired_goal"].shape == (2,)
    assert goal_data.physics_rows.shape == (len(goal_data.observation_rows), 2)
    np.testing.assert_allclose(goal_data.physics, 10 * goal_data.next_observations[:, :2], rtol=1e-5)
    goal_data.save(tmp_path / "data")
    assert OfflineDataset.load(tmp_path / "data").env_id == GOAL_POINT


def test_goal_rewards_are_the_envs_compute_reward_on_the_achieved_goals(goal_data: OfflineDataset) -> None:
    env = make_env(GOAL_POINT)
    goal = np.array([0.1, -0.05])
    next_obs, rewards = goal_data.goal_reward_samples(env.unwrapped.compute_reward, goal, 300, seed=1)
    np.testing.assert_array_equal(rewards, np.linalg.norm(10 * next_obs[:, :2] - goal, axis=1) <= 0.15)
    with pytest.raises(ValueError, match="physics rows have dim 2, the desired goal 3"):
        goal_data.goal_reward_samples(env.unwrapped.compute_reward, np.zeros(3))


def test_the_goal_wrapper_infers_w_from_each_episodes_goal(goal_model: SCTD3, goal_data: OfflineDataset) -> None:
    env = ZeroShotWrapper(make_env(GOAL_POINT), goal_model, n_reward_samples=500, seed=3)
    assert env.mode == "goal"
    tasks = []
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        samples = goal_data.goal_reward_samples(env.unwrapped.compute_reward, info["desired_goal"], 500, seed=3)
        np.testing.assert_allclose(env.task, goal_model.infer_task(*samples), atol=1e-6)
        np.testing.assert_array_equal(obs[-6:], env.task)
        tasks.append(env.task.copy())
    assert np.abs(tasks[0] - tasks[1]).max() > 0.1 and np.abs(tasks[1] - tasks[2]).max() > 0.1  # w follows the goal
    raw = ZeroShotWrapper(gym.make(GOAL_POINT), goal_model, n_reward_samples=500, seed=3)  # the Dict env itself
    obs, _ = raw.reset(seed=2)
    np.testing.assert_allclose(obs["task"], tasks[2], atol=1e-6)
    mean, _ = evaluate_policy(goal_model, Monitor(env), n_eval_episodes=2)
    assert np.isfinite(mean)
    with pytest.raises(ValueError, match=r"set per goal .*not online"):
        env.reset_task()


def test_the_goal_wrapper_passes_the_checkers(goal_model: SCTD3) -> None:
    flat = ZeroShotWrapper(make_env(GOAL_POINT), goal_model, n_reward_samples=300)
    on_dict = ZeroShotWrapper(gym.make(GOAL_POINT), goal_model, n_reward_samples=300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(flat, skip_render_check=True)  # SB3's checker wants a goal env's observations to be its Dict
        gym_check_env(on_dict, skip_render_check=True)
        sb3_check_env(on_dict)


def test_the_planning_agent_runs_through_the_wrapper(goal_model: SCTD3) -> None:
    agent = HierarchicalSC(goal_model, n_cells=30, seed=0)
    env = ZeroShotWrapper(make_env(GOAL_POINT), agent, n_reward_samples=500)
    assert env.observation_space == make_env(GOAL_POINT).observation_space  # the agent holds its task
    env.reset(seed=0)
    np.testing.assert_array_equal(agent.task, env.task)
    mean, _ = evaluate_policy(agent, Monitor(env), n_eval_episodes=2)  # type: ignore[arg-type]
    assert np.isfinite(mean)
    with pytest.raises(ValueError, match="flat Box"):
        ZeroShotWrapper(gym.make(GOAL_POINT), agent)


def test_optimism_prefers_the_unseen_cluster_even_to_a_reward_found() -> None:
    counts, sums = torch.tensor([50, 0, 20, 5]), torch.zeros(4, dtype=torch.float64)
    w = optimistic_cluster_task(counts, sums, 0.5)
    assert int(w.argmax()) == 1 and float(w[0]) == float(w[2]) == float(w[3])  # seen and unrewarded: alike
    np.testing.assert_array_equal(cluster_mean_task(counts, sums), 0)  # the plain means: no preference
    sums[2] = 20.0  # cluster 2 pays 1 a step
    w = optimistic_cluster_task(counts, sums, 0.5)
    assert int(w.argmax()) == 1 and float(w[2]) > float(w[0])  # still unseen: worth a look
    sums[0] = 1e-20  # a reward too small for normalize_task keeps its order
    w = optimistic_cluster_task(counts, sums, 0.5)
    assert float(w[2]) > float(w[0]) > float(w[3])
    np.testing.assert_array_equal(optimistic_cluster_task(torch.zeros(4), torch.zeros(4), 0.5), 0.5)


def test_once_every_cluster_is_seen_w_is_the_plain_means() -> None:
    counts, sums = torch.tensor([1, 2, 1, 3]), torch.tensor([1.0, -2.0, 0.5, 3.0], dtype=torch.float64)
    plain = normalize_task(cluster_mean_task(counts, sums), center=True)
    for optimism in (0.1, 0.5, 2.0):
        np.testing.assert_allclose(normalize_task(optimistic_cluster_task(counts, sums, optimism), center=True),
                                   plain, atol=1e-12)


def test_online_w_is_the_optimistic_task_of_the_steps_seen(goal_model: SCTD3) -> None:
    env = ZeroShotWrapper(make_env(GOAL_POINT), goal_model, online=True, optimism=0.5)
    env.reset(seed=0)
    seen, rewards = [], []
    for _ in range(40):
        _, reward, _, truncated, _ = env.step(env.action_space.sample())
        seen.append(env.model_observation.copy())
        rewards.append(float(reward))
        if truncated:
            env.reset()
    cluster = goal_model.cluster(np.stack(seen))
    counts = np.bincount(cluster, minlength=6)
    np.testing.assert_array_equal(env.cluster_counts, counts)
    sums = torch.as_tensor(np.bincount(cluster, weights=rewards, minlength=6))
    expected = normalize_task(optimistic_cluster_task(torch.as_tensor(counts), sums, 0.5), center=True)
    np.testing.assert_allclose(env.task, expected.numpy(), atol=1e-6)


def test_evaluate_on_env_reports_return_success_and_first_episodes(goal_model: SCTD3) -> None:
    result = evaluate_on_env(goal_model, lambda: make_env(GOAL_POINT), n_episodes=3, n_reward_samples=500)
    assert len(result["returns"]) == 3 and result["success"] is not None
    assert (result["first_success_episode"] is None) == (result["success"] == 0)
    random = evaluate_on_env(None, lambda: make_env(GOAL_POINT), n_episodes=3)
    assert random["return"] == pytest.approx(np.mean(random["returns"]))
    batches: list[int] = []  # reward_of on more than one observation: the dataset relabelled

    def step_cost_of(next_obs: np.ndarray) -> np.ndarray:
        if len(next_obs) > 1:
            batches.append(len(next_obs))
        return -np.ones(len(next_obs))

    step_cost = evaluate_on_env(goal_model, lambda: make_env(GOAL_POINT), reward_of=step_cost_of, n_episodes=2,
                                n_reward_samples=500)
    assert len(batches) == 1  # the dataset relabelled once, for the fit and the task alike
    assert step_cost["returns"] == [-20.0, -20.0]  # summed from reward_of, not the env's
    assert step_cost["first_reward_episode"] is None  # never above the smallest reward before it
    assert (result["task"], random["task"], step_cost["task"]) == ("goals", "goals", "reward_of")
    assert result["reward_fit"] is None and step_cost["reward_fit"] == 1.0  # a fit of a fixed task only
    raw = evaluate_on_env(None, lambda: gym.make(GOAL_POINT), reward_of=step_cost_of, n_episodes=1)  # Dict obs
    assert raw["returns"] == [-20.0]
    with pytest.raises(ValueError, match=r"online inference on a goal env .* must share one goal"):
        evaluate_on_env(goal_model, lambda: make_env(GOAL_POINT), online=True, n_episodes=2)


def test_evaluate_on_env_sums_the_reward_parts_the_env_reports() -> None:
    random = evaluate_on_env(None, lambda: make_env("Reacher-v5"), n_episodes=2)
    assert set(random["reward_parts"]) == {"reward_dist", "reward_ctrl"}
    assert sum(random["reward_parts"].values()) == pytest.approx(random["return"], rel=1e-5)
    assert random["reward_parts"]["reward_ctrl"] < 0
    assert evaluate_on_env(None, lambda: make_env(GOAL_POINT), n_episodes=1)["reward_parts"] == {}
    info = {"reward_dist": np.float32(-0.5), "reward_ctrl": np.array(-1.0), "reward_flag": True,
            "reward_approx": 0.3, "reward_vec": np.zeros(2), "is_success": 1.0}
    assert reward_parts(info) == {"reward_dist": -0.5, "reward_ctrl": -1.0}  # numbers, not sb3-sc's reward_approx


def test_env_errors_say_what_is_wrong() -> None:
    with pytest.raises(EnvError, match=r"unknown env id 'Hoper-v5'.*--import MODULE.*Hopper-v5"):
        make_env("Hoper-v5")
    with pytest.raises(EnvError, match=r"observation keys \['velocity'\] are not in"):
        make_env(GOAL_POINT, obs_keys=["velocity"])
    with pytest.raises(EnvError, match="need a Dict one"):
        make_env("Pendulum-v1", obs_keys=["observation"])
    with pytest.raises(EnvError, match=r"Pendulum-v1: .*check --env-kwargs"):
        make_env("Pendulum-v1", env_kwargs={"no_such_arg": 1})
    assert make_env("PointMaze_UMaze-v3").observation_space.shape == (4,)  # gymnasium-robotics without --import


def test_goals_a_wrapper_filtered_out_leave_the_wrapper_online(goal_model: SCTD3) -> None:
    from gymnasium.wrappers import FilterObservation, FlattenObservation

    hidden = FlattenObservation(FilterObservation(gym.make(GOAL_POINT), ["observation"]))
    assert not has_goals(hidden) and has_goals(make_env(GOAL_POINT)) and has_goals(gym.make(GOAL_POINT))
    assert ZeroShotWrapper(hidden, goal_model).mode == "online"


def test_a_continuing_task_that_moves_its_goal_moves_w(goal_model: SCTD3) -> None:
    env = ZeroShotWrapper(make_env(GOAL_POINT), goal_model, n_reward_samples=300)
    env.reset(seed=0)
    before = env.task.copy()
    env.unwrapped.goal = env.unwrapped.goal + 0.3  # as PointMaze's continuing task draws a new goal
    env.step(env.action_space.sample())
    assert np.abs(env.task - before).max() > 0.1
    np.testing.assert_array_equal(env._goal, env.unwrapped.goal)


def test_data_of_one_entry_point_serves_its_other_ids() -> None:
    from sb3_sc.cli.usage import same_dynamics

    assert same_dynamics("PointMaze_UMaze-v3", "PointMaze_UMazeDense-v3")  # only the reward differs
    assert not same_dynamics("PointMaze_UMaze-v3", "HalfCheetah-v5")
    assert not same_dynamics("SC/point_mass_maze-v0", "SC/pointmaze-u-v0")  # sb3-sc's own: the id itself


def test_the_env_s_recorded_reward_must_vary(goal_model: SCTD3) -> None:
    flat = OfflineDataset.collect(gym.make("Pendulum-v1"), 300, seed=0, progress_bar=False)
    flat.reward_rows[:] = 0.0  # an ExORL file without rewards loads as zeros
    model = SCTD3("MlpPolicy", gym.make("Pendulum-v1"), dataset=flat, n_clusters=4, latent_dim=4, batch_size=32,
                  policy_kwargs=TINY)
    with pytest.raises(ValueError, match=r"recorded the same reward .* pass a reward function"):
        evaluate_on_env(model, lambda: gym.make("Pendulum-v1"), n_episodes=1)


def test_online_the_planning_agent_plans_its_way_to_unseen_clusters(goal_model: SCTD3) -> None:
    agent = HierarchicalSC(goal_model, n_cells=30, seed=0)
    env = ZeroShotWrapper(make_env(GOAL_POINT), agent, online=True)
    env.reset(seed=0)
    assert agent.mode == "auto" and agent.acting_mode == "plan"  # exploring: every unseen cluster is a place
    np.testing.assert_array_equal(agent.task, env.task)
