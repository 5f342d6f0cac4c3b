"""save/load keeps every network, optimiser, cluster centre and the dataset reference."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from sb3_sc import SCTD3, GoalTD3

TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
MAZE = "SC/point_mass_maze-v0"


@pytest.mark.parametrize("features", ["minpath", "laplacian"])
def test_save_load_exact(maze_dataset, tmp_path, features):
    maze_dataset.save(tmp_path / "data")
    env = gym.make(MAZE)
    model = SCTD3("MlpPolicy", env, dataset=maze_dataset, features=features, n_clusters=6, latent_dim=4,
                  batch_size=32, seed=0, policy_kwargs=TINY)
    model.learn(30)
    w = model.infer_task(maze_dataset.next_observations, maze_dataset.relabel("goal_03"))
    model.set_task(w)
    model.save(tmp_path / "model")
    loaded = SCTD3.load(tmp_path / "model", env=env)
    assert loaded.dataset is not None and len(loaded.dataset) == len(maze_dataset), "dataset reloaded by path"
    obs = maze_dataset.observations[:50]
    np.testing.assert_array_equal(loaded.predict(obs, task=w, deterministic=True)[0],
                                  model.predict(obs, task=w, deterministic=True)[0])
    np.testing.assert_array_equal(loaded.successor_clusters(obs, task=w), model.successor_clusters(obs, task=w))
    np.testing.assert_array_equal(loaded.cluster(obs), model.cluster(obs))
    torch.testing.assert_close(loaded.policy.clusterer.centers, model.policy.clusterer.centers)
    for name in ("actor", "critic"):
        a = getattr(loaded, name).optimizer.state_dict()["state"]
        b = getattr(model, name).optimizer.state_dict()["state"]
        assert a.keys() == b.keys() and all(torch.equal(a[k]["exp_avg"], b[k]["exp_avg"]) for k in a)
    enc_a = loaded.policy.encoder.optimizer.state_dict()["state"]
    assert enc_a and all(torch.equal(enc_a[k]["exp_avg"], model.policy.encoder.optimizer.state_dict()["state"][k]
                                     ["exp_avg"]) for k in enc_a)
    loaded.learn(10, reset_num_timesteps=False)  # resumed training continues
    assert loaded.num_timesteps == 40


def test_goal_td3_save_load(maze_dataset, tmp_path):
    env = gym.make(MAZE)
    model = GoalTD3("MlpPolicy", env, dataset=maze_dataset, batch_size=32, seed=0,
                    policy_kwargs={"hidden_dim": 32, "branch_dim": 16})
    model.learn(20)
    model.save(tmp_path / "goal.zip")
    loaded = GoalTD3.load(tmp_path / "goal.zip", env=env, dataset=maze_dataset)
    s, g = maze_dataset.observations[:10], maze_dataset.next_observations[10:20]
    np.testing.assert_array_equal(loaded.distance(s, g), model.distance(s, g))
    np.testing.assert_array_equal(loaded.predict(s, goal=g[0])[0], model.predict(s, goal=g[0])[0])
