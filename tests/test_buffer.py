"""OfflineReplayBuffer: the dataset's rows as SB3's replay buffer, the one storage of an offline model."""

import shutil

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import TD3
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import configure
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.buffers import OfflineReplayBuffer

MAZE = "SC/point_mass_maze-v0"
TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}


def tiny_sc(dataset: OfflineDataset | None, **kwargs) -> SCTD3:
    return SCTD3("MlpPolicy", gym.make(MAZE), dataset=dataset, n_clusters=6, latent_dim=4, batch_size=32, seed=0,
                 policy_kwargs=TINY, **kwargs)


def transition_index(d: OfflineDataset) -> dict[bytes, int]:
    """Each transition's (s, a, s') bytes -> its index."""
    return {np.concatenate([s, a, s2]).tobytes(): i
            for i, (s, a, s2) in enumerate(zip(d.observations, d.actions, d.next_observations))}


@pytest.fixture(scope="module")
def terminal_dataset() -> OfflineDataset:
    """Three episodes of 3, 2 and 4 transitions; the second ends in a terminal state. Row r's values are r."""
    lengths = np.array([3, 2, 4])
    rows = int((lengths + 1).sum())
    r = np.arange(rows, dtype=np.float32)[:, None]
    actions = np.tile(r / rows, (1, 2))
    discounts = np.ones(rows, np.float32)
    discounts[6] = 0.0  # last row of episode 2 (rows 4, 5, 6)
    return OfflineDataset(np.tile(r, (1, 4)), actions, discounts, np.tile(r, (1, 4)).astype(np.float64), lengths)


def test_sample_gives_dataset_transitions_with_the_rewards(maze_dataset):
    d = maze_dataset
    rewards = d.relabel("goal_00")
    buf = OfflineReplayBuffer(d, rewards=rewards)
    assert isinstance(buf, ReplayBuffer) and buf.size() == len(d) and buf.full
    assert buf.timeouts.sum() == d.n_episodes and buf.dones.sum() == d.n_episodes
    index = transition_index(d)
    batch = buf.sample(512)
    assert isinstance(batch, ReplayBufferSamples)
    for s, a, s2, r, done in zip(batch.observations.numpy(), batch.actions.numpy(), batch.next_observations.numpy(),
                                 batch.rewards.numpy(), batch.dones.numpy()):
        i = index[np.concatenate([s, a, s2]).tobytes()]
        assert r[0] == rewards[i]
        assert done[0] == 0, "timeouts are not terminal (SB3's handle_timeout_termination)"
    assert not OfflineReplayBuffer(d).sample(64).rewards.any(), "reward-free data: zero rewards"


def test_buffer_views_the_dataset_rows(maze_dataset):
    d = maze_dataset
    buf = OfflineReplayBuffer(d)
    assert buf.observations.shape == (len(d.observation_rows), 1, 4)
    for array, rows in ((buf.observations, d.observation_rows), (buf.actions, d.action_rows),
                        (buf.discounts, d.discount_rows)):
        assert np.shares_memory(array, rows)
    assert not hasattr(buf, "next_observations"), "s' is read by index, never stored"
    # one storage: the model's SB3 buffer and its tensor sampler both view the dataset's rows
    model = tiny_sc(d)
    assert isinstance(model.replay_buffer, OfflineReplayBuffer)
    assert np.shares_memory(model.replay_buffer.observations, d.observation_rows)
    assert model.sampler is not None
    for tensor, rows in ((model.sampler.observation_rows, d.observation_rows),
                         (model.sampler.action_rows, d.action_rows), (model.sampler.next_rows, d.next_rows)):
        assert np.shares_memory(tensor.numpy(), rows)


def test_terminals_and_timeouts(terminal_dataset):
    d = terminal_dataset
    buf = OfflineReplayBuffer(d)
    # rows 0, 4, 7 open episodes; rows 3, 6, 11 end them, row 6 in a terminal state
    np.testing.assert_array_equal(np.flatnonzero(buf.dones[:, 0]), [3, 6, 11])
    np.testing.assert_array_equal(np.flatnonzero(buf.timeouts[:, 0]), [3, 11])
    every = buf._get_samples(buf.next_rows)  # every transition, in order
    np.testing.assert_array_equal(every.observations[:, 0].numpy(), [0, 1, 2, 4, 5, 7, 8, 9, 10])
    np.testing.assert_array_equal(every.next_observations[:, 0].numpy(), [1, 2, 3, 5, 6, 8, 9, 10, 11])
    np.testing.assert_array_equal(every.dones[:, 0].numpy(), [0, 0, 0, 0, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(every.actions.numpy(), d.actions)
    batch = buf.sample(200)
    np.testing.assert_array_equal(batch.dones[:, 0].numpy(), batch.next_observations[:, 0].numpy() == 6)
    assert set(batch.observations[:, 0].numpy()) == {0, 1, 2, 4, 5, 7, 8, 9, 10}, "never a reset row's pair"


def test_actions_scaled_and_spaces_checked(maze_dataset):
    buf = OfflineReplayBuffer(maze_dataset, action_space=gym.spaces.Box(-2.0, 2.0, (2,), np.float32))
    np.testing.assert_allclose(buf.actions[:, 0], maze_dataset.action_rows / 2, atol=1e-7)
    with pytest.raises(ValueError, match="do not match"):
        OfflineReplayBuffer(maze_dataset, gym.spaces.Box(-1, 1, (5,)))
    with pytest.raises(ValueError, match="rewards for"):
        OfflineReplayBuffer(maze_dataset, rewards=np.zeros(3))
    with pytest.raises(TypeError, match="no new transitions"):
        buf.add(np.zeros(4), np.zeros(4), np.zeros(2), np.zeros(1), np.zeros(1), [{}])


def test_sb3_td3_trains_on_relabelled_buffer(maze_dataset):
    """The oracle's use: SB3's own TD3 on the dataset with a task's true reward, in the same buffer type."""
    env = gym.make(MAZE, task="goal_00")
    model = TD3("MlpPolicy", env, buffer_size=1, learning_starts=0, batch_size=32, seed=0,
                policy_kwargs={"net_arch": [32]})
    model.replay_buffer = maze_dataset.to_replay_buffer(env.observation_space, env.action_space,
                                                        rewards=maze_dataset.relabel("goal_00"))
    assert isinstance(model.replay_buffer, OfflineReplayBuffer)
    model.set_logger(configure(None, []))
    model.train(gradient_steps=5, batch_size=32)
    assert model._n_updates == 5


def test_online_keeps_sb3_buffer():
    assert type(tiny_sc(None).replay_buffer) is ReplayBuffer


def test_load_without_dataset_builds_no_buffer(maze_dataset, tmp_path):
    data = maze_dataset
    data.save(tmp_path / "data")
    model = tiny_sc(data)
    model.learn(5)
    model.save(tmp_path / "model")
    loaded = SCTD3.load(tmp_path / "model", env=gym.make(MAZE))
    assert loaded.replay_buffer is None and loaded.sampler is None and loaded._dataset is None, "nothing read"
    loaded.learn(5, reset_num_timesteps=False)  # offline learning reads the dataset and views it
    assert isinstance(loaded.replay_buffer, OfflineReplayBuffer) and loaded.num_timesteps == 10
    given = SCTD3.load(tmp_path / "model", env=gym.make(MAZE), dataset=data)
    assert given.dataset is data and np.shares_memory(given.replay_buffer.observations, data.observation_rows)
    shutil.rmtree(tmp_path / "data")
    with pytest.raises(FileNotFoundError, match="pass dataset="):
        SCTD3.load(tmp_path / "model", env=gym.make(MAZE)).learn(1)
