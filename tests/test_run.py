"""Tiny learn() runs of every variant, online and offline, with SB3 callbacks."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_sc import SCTD3, ClusterRewardWrapper, GoalTD3, OfflineDataset, TaskConditionedObservation
from sb3_sc.evaluation import ZeroShotEvalCallback, evaluate_zero_shot, infer_from_dataset

TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
MAZE = "SC/point_mass_maze-v0"


def tiny(env, data, **kwargs):
    kwargs.setdefault("n_clusters", 6)
    return SCTD3("MlpPolicy", env, dataset=data, latent_dim=4, batch_size=32, seed=0, policy_kwargs=TINY, **kwargs)


@pytest.mark.parametrize(("features", "clustering"), [("minpath", "kmeans"), ("laplacian", "kmeans"),
                                                      ("minpath", None), ("laplacian", None),
                                                      ("minpath", "kcenters"), ("laplacian", "kcenters")])
def test_learn_every_variant(maze_dataset, features, clustering):
    env = gym.make(MAZE)
    refits = {"refit_every": 10, "n_points": 200} if clustering == "kcenters" else None
    goal = {} if features == "laplacian" else None  # a goal reacher beside the Laplacian latent, for the planner
    model = tiny(env, maze_dataset, features=features, clustering=clustering, clustering_kwargs=refits,
                 goal_reacher_kwargs=goal)
    model.learn(40)
    assert model.num_timesteps == 40 and model._n_updates == 40
    logs = model._last_logs
    assert "psi_loss" in logs and "actor_loss" in logs
    assert "goal_q_loss" in logs and "latent_loss" in logs
    w = model.infer_task(maze_dataset.next_observations, maze_dataset.relabel("goal_05"))
    assert w.shape == (model.task_dim,)
    obs = maze_dataset.observations[:5]
    action, _ = model.predict(obs, task=w, deterministic=True)
    with torch.no_grad():  # pi(s; w): the actor's output on [s, w]
        expected = model.actor(torch.as_tensor(np.concatenate([obs, np.tile(w, (5, 1))], -1))).numpy()
    np.testing.assert_allclose(action, expected, rtol=0, atol=1e-6)


def test_same_seed_same_result(maze_dataset):
    runs = []
    for _ in range(2):
        model = tiny(gym.make(MAZE), maze_dataset)
        model.learn(25)
        runs.append(model.successor_clusters(maze_dataset.observations[:20], task=np.ones(6) - np.eye(6)[0]))
    np.testing.assert_array_equal(*runs)


def test_online_reward_free_learning():
    env = gym.make(MAZE)
    model = SCTD3("MlpPolicy", env, n_clusters=6, latent_dim=4, batch_size=32, seed=0, policy_kwargs=TINY,
                  online_kwargs={"learning_starts": 50})
    model.learn(150)
    assert model.replay_buffer.size() == 150 and model._n_updates > 0
    tasks = model._exploration
    assert tasks.shape == (1, 6) and np.linalg.norm(tasks) == pytest.approx(6**0.5, rel=1e-5)


def test_goal_td3_learns_and_acts(maze_dataset):
    env = gym.make(MAZE)
    model = GoalTD3("MlpPolicy", env, dataset=maze_dataset, batch_size=32, seed=0,
                    policy_kwargs={"hidden_dim": 32, "branch_dim": 16})
    model.learn(30)
    goal = maze_dataset.next_observations[100]
    action, _ = model.predict(maze_dataset.observations[:3], goal=goal)
    assert action.shape == (3, 2)
    d = model.distance(maze_dataset.observations[:4], maze_dataset.next_observations[:4])
    assert d.shape == (4,)
    np.testing.assert_allclose(model.distance(maze_dataset.next_observations[:4], maze_dataset.observations[:4]), d,
                               rtol=1e-6)  # Eq. (5) is symmetric
    g = model.infer_task(maze_dataset.next_observations, maze_dataset.relabel("goal_00"))
    np.testing.assert_array_equal(g, maze_dataset.next_observations[np.argmax(maze_dataset.relabel("goal_00"))])


def test_callbacks_checkpoint_and_zero_shot_eval(maze_dataset, tmp_path):
    model = tiny(gym.make(MAZE), maze_dataset)
    checkpoint = CheckpointCallback(save_freq=20, save_path=str(tmp_path / "ckpt"), name_prefix="sc")
    evaluation = ZeroShotEvalCallback(MAZE, "goal_00", n_reward_samples=500, eval_freq=20, n_eval_episodes=1,
                                      log_path=str(tmp_path / "eval"))
    model.learn(40, callback=[checkpoint, evaluation], progress_bar=True)
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == ["sc_20_steps.zip", "sc_40_steps.zip"]
    assert len(evaluation.evaluations_results) == 2
    w = evaluation.eval_env.get_attr("task")[0]
    np.testing.assert_array_equal(w, infer_from_dataset(model, "goal_00", 500, 0))


def test_wrappers_and_sb3_evaluate_policy(maze_dataset):
    model = tiny(gym.make(MAZE), maze_dataset)
    model.learn(20)
    w = model.infer_task(maze_dataset.next_observations, maze_dataset.relabel("goal_10"))
    env = TaskConditionedObservation(gym.make(MAZE, task="goal_10"), model.task_dim, task=w)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (10,) and np.array_equal(obs[4:], w)
    mean, _ = evaluate_policy(model, env, n_eval_episodes=1)
    assert np.isfinite(mean)
    resampled = TaskConditionedObservation(gym.make(MAZE), 6)
    a, b = resampled.reset(seed=0)[0][4:], resampled.reset()[0][4:]
    assert not np.array_equal(a, b) and np.linalg.norm(a) == pytest.approx(6**0.5, rel=1e-5)
    wrapped = ClusterRewardWrapper(gym.make(MAZE), model, task=w)
    wrapped.reset(seed=0)
    _, reward, _, _, info = wrapped.step(np.zeros(2, np.float32))
    assert 0 <= info["cluster"] < 6 and reward == info["reward_approx"] == pytest.approx(w[info["cluster"]])


def test_evaluate_zero_shot(maze_dataset):
    model = tiny(gym.make(MAZE), maze_dataset)
    model.learn(10)
    results = evaluate_zero_shot(model, MAZE, ["goal_00", "reach_top_left"], n_episodes=2, n_reward_samples=500)
    assert set(results) == {"goal_00", "reach_top_left"}
    for r in results.values():
        assert len(r["returns"]) == 2 and 0 <= r["success"] <= 1
    kept = evaluate_zero_shot(model, MAZE, ["goal_00", "goal_05"], n_episodes=2, n_reward_samples=500,
                              keep_observations=True, seed=7)
    episodes = kept["goal_00"]["observations"]
    assert len(episodes) == 2 and all(len(o) == 1001 for o in episodes), "the reset observation, then 1000 steps"
    assert kept["goal_00"]["condition"].shape == (model.task_dim,) and len(kept["goal_00"]["reached"]) == 2
    # episode j of every task starts from reset(seed + j), whichever tasks are evaluated beside it (the grid's
    # oracle evaluates one task per job: it starts where the zero-shot agents do)
    alone = evaluate_zero_shot(model, MAZE, ["goal_05"], n_episodes=2, n_reward_samples=500, keep_observations=True,
                               seed=7)
    for j in range(2):
        start = gym.make(MAZE, task="goal_00").reset(seed=7 + j)[0]
        for starts in (kept["goal_00"], kept["goal_05"], alone["goal_05"]):
            np.testing.assert_array_equal(starts["observations"][j][0], start)


def test_nan_loss_stops_training(maze_dataset, tmp_path):
    model = tiny(gym.make(MAZE), maze_dataset)
    model.learn(10)
    model.save(tmp_path / "last")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(model.policy.encoder.net[0], "forward", lambda x: x.sum(-1, keepdim=True).expand(-1, 32) * np.nan)
        with pytest.raises(FloatingPointError, match=r"train/\w+ is nan at gradient step \d+"):
            model.learn(10, reset_num_timesteps=False)
    SCTD3.load(tmp_path / "last", dataset=maze_dataset)  # the last checkpoint stays valid


def test_bad_arguments(maze_dataset):
    env = gym.make(MAZE)
    with pytest.raises(ValueError, match="Unknown features 'pixels'"):
        tiny(env, maze_dataset, features="pixels")
    with pytest.raises(ValueError, match="Unknown clustering 'dbscan'"):
        tiny(env, maze_dataset, clustering="dbscan")
    with pytest.raises(ValueError, match=r"SCTD3 no longer has schedule='sequential': .*benchmarks/studies/levers"):
        tiny(env, maze_dataset, schedule="sequential")
    model = tiny(env, maze_dataset)
    with pytest.raises(ValueError, match=r"task must have shape \(6,\)"):
        model.set_task(np.zeros(5))
    with pytest.raises(ValueError, match="task has dim 5, this model needs 6"):
        model.predict(maze_dataset.observations[:2], task=np.zeros(5))
    with pytest.raises(ValueError, match="no task"):
        model.predict(maze_dataset.observations[:2])
    with pytest.raises(ValueError, match="observation has last dim 3"):
        model.predict(np.zeros((2, 3)), task=np.zeros(6))
    walker = OfflineDataset.collect(gym.make("SC/walker-v0"), 20, progress_bar=False)
    with pytest.raises(ValueError, match="obs dim 24 and action dim 6"):
        tiny(env, walker)
    other_maze = OfflineDataset(maze_dataset.observation_rows, maze_dataset.action_rows, maze_dataset.discount_rows,
                                maze_dataset.physics_rows, maze_dataset.episode_lengths, domain="pointmaze-u")
    with pytest.raises(ValueError, match="does not match the env's domain 'point_mass_maze'"):
        tiny(env, other_maze)


@pytest.mark.parametrize("algo", ["goaltd3", "sf_laplacian"])
def test_bf16_step_agrees_with_fp32(maze_dataset, algo):
    """Same seed, same batch: a bf16 autocast step's losses and weight update match fp32's.

    Variants without discrete features: with clusters, a rounding can move a state to another
    cluster and change its one-hot feature (the minpath distances are compared below)."""
    def make(precision):
        if algo == "goaltd3":
            return GoalTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, batch_size=32, seed=0,
                           goal_mix=(0.5, 0.0, 0.5), precision=precision,
                           policy_kwargs={"hidden_dim": 32, "branch_dim": 16})
        return tiny(gym.make(MAZE), maze_dataset, features="laplacian", clustering=None, precision=precision)

    models = {p: make(p) for p in ("fp32", "bf16")}
    for model in models.values():
        model.learn(1)  # each parameter's .grad is now its gradient of this step
    fp32, bf16 = (models[p]._last_logs for p in ("fp32", "bf16"))
    assert set(fp32) == set(bf16)
    for key in [k for k in fp32 if k.endswith("_loss")]:  # not the mean Q: a mean of signed values near 0
        assert float(bf16[key]) == pytest.approx(float(fp32[key]), rel=0.05, abs=1e-3), key
    grads = {}
    for precision, model in models.items():
        trained = [p for p in model.policy.parameters() if p.requires_grad]  # not the targets
        assert all(p.dtype == p.grad.dtype == torch.float32 for p in trained)  # fp32 master weights
        grads[precision] = torch.cat([p.grad.flatten() for p in trained])
    # not much closer: actor gradients pass through the min over twins, which a rounding can flip
    assert torch.nn.functional.cosine_similarity(grads["fp32"], grads["bf16"], dim=0) > 0.95


def test_bf16_distances_agree_with_fp32(maze_dataset):
    """The minpath distances (the encoder's targets) under bf16 autocast match fp32's."""
    model = tiny(gym.make(MAZE), maze_dataset, learning_rate=1e-3)
    model.learn(300)
    obs, goals = maze_dataset.observations[:200], maze_dataset.observations[200:400]
    fp32 = model.distance(obs, goals)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        bf16 = model.distance(obs, goals)
    assert np.median(np.abs(bf16 - fp32) / fp32) < 0.02
