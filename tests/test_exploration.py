"""RND exploration (sb3_sc.exploration): the novelty signal, the relabelling buffer, collect(policy="rnd"), the CLI."""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch

from sb3_sc import OfflineDataset
from sb3_sc.cli import main
from sb3_sc.exploration import CPU_SIZES, RND, RNDExplorer, RunningMeanStd, URLBTD3Policy

TINY = replace(CPU_SIZES, hidden_dim=16, rep_dim=16, batch_size=32, learning_starts=200)


def test_running_mean_std_matches_numpy():
    rms, x = RunningMeanStd((3,)), torch.randn(500, 3) * 2 + 1
    for chunk in x.split(64):
        rms.update(chunk)
    np.testing.assert_allclose(rms.mean, x.mean(0), atol=1e-4)
    np.testing.assert_allclose(rms.var, x.var(0, unbiased=False), rtol=1e-3)


def test_rnd_reward_falls_on_states_seen_often():
    torch.manual_seed(0)
    rnd = RND(obs_dim=4, hidden_dim=32, rep_dim=16, learning_rate=1e-3)
    seen, novel = torch.tensor([0.1, -0.2, 0.0, 0.3]), torch.tensor([2.0, 1.5, -1.0, 0.5])
    batch = seen + 0.3 * torch.randn(256, 4)  # visits around one state
    first = rnd.update(batch[:64]).mean()
    for _ in range(150):
        rnd.update(batch[torch.randint(0, 256, (64,))])
    reward = rnd.normalise(rnd.error(torch.stack([seen, novel])).detach())
    assert rnd.error(seen[None]).item() < 0.1 * first.item()
    assert reward[1] > 10 * reward[0]


def test_buffer_rewards_are_intrinsic_and_fresh():
    env = gym.make("SC/point_mass_maze-v0")
    explorer = RNDExplorer(env, TINY, buffer_size=500, seed=0)
    obs = np.zeros((1, 4), np.float32)
    for i in range(300):  # next states: one state 299 times, then a novel one
        nxt = np.full((1, 4), 0.25 if i == 299 else 0.0, np.float32)
        explorer.buffer.add(obs, nxt, np.zeros((1, 2), np.float32), np.zeros(1), np.zeros(1), [{}])
    for _ in range(30):
        explorer.model.train(gradient_steps=1, batch_size=TINY.batch_size)
    explorer.buffer._get_samples(np.arange(298))  # relabel every stored transition with the current predictor
    rewards = explorer.buffer.rewards[:300, 0]
    assert rewards[299] > 10 * np.median(rewards[:299]) > 0  # the rewards stored are RND's, not the env's zeros
    env.close()


def test_collect_rnd_is_valid_and_starts_at_the_urlb_start():
    env = gym.make("SC/point_mass_maze-v0")
    data = OfflineDataset.collect(env, 1_200, policy="rnd", seed=3, progress_bar=False)  # seed steps only
    assert len(data) == 1_200 and data.domain == "point_mass_maze"
    np.testing.assert_array_equal(data.episode_lengths, [1000, 200])
    x, y = data.observation_rows[data.row_starts, :2].T
    assert (x < 0).all() and (y > 0).all()  # URLB start: the top-left room
    assert np.abs(data.actions).max() <= 1 and (data.reward_rows == 0).all()
    env.close()


def test_collect_with_a_learning_explorer_is_reproducible():
    env = gym.make("SC/point_mass_maze-v0")
    runs = []
    for seed in (1, 1, 2):
        explorer = RNDExplorer(env, TINY, buffer_size=1_000, seed=seed)
        runs.append(OfflineDataset.collect(env, 500, policy=explorer, seed=seed, reset="urlb", progress_bar=False))
        assert explorer.steps == 500 and explorer.model._n_updates == (500 - TINY.learning_starts) // 4 + 1
    a, b, c = runs
    assert len(a) == 500 and a.n_episodes == 1
    np.testing.assert_array_equal(a.observation_rows, b.observation_rows)
    np.testing.assert_array_equal(a.physics_rows, b.physics_rows)
    assert not np.array_equal(a.action_rows, c.action_rows)
    env.close()


def test_rnd_data_do_not_depend_on_torch_threads():
    """At the CPU sizes, 2 threads round the networks' products otherwise than 1 and the data drift apart
    (measured: other data after 1,200 steps); the explorer pins one thread while it works."""
    env, sizes, before = gym.make("SC/walker-v0"), replace(CPU_SIZES, learning_starts=200), torch.get_num_threads()
    digests = []
    try:
        for n in (1, 2):
            torch.set_num_threads(n)
            explorer = RNDExplorer(env, sizes, buffer_size=1_200, seed=0)
            digests.append(OfflineDataset.collect(env, 1_200, policy=explorer, seed=0, progress_bar=False).digest())
            assert torch.get_num_threads() == n  # restored after each step
    finally:
        torch.set_num_threads(before)
    assert digests[0] == digests[1]
    env.close()


def test_the_agent_has_urlb_networks():
    explorer = RNDExplorer(gym.make("SC/walker-v0"), TINY)
    for net in (explorer.model.actor.mu, explorer.model.critic.qf0, explorer.model.critic_target.qf1):
        assert [type(m) for m in net[:3]] == [torch.nn.Linear, torch.nn.LayerNorm, torch.nn.Tanh]
    assert explorer.model.critic.q_networks[1] is explorer.model.critic.qf1
    with pytest.raises(ValueError, match=r"net_arch=\[h, h\]"):
        URLBTD3Policy(explorer.model.observation_space, explorer.model.action_space, lambda _: 1e-3, net_arch=[8])


def test_unknown_policy_and_bad_spaces():
    env = gym.make("SC/point_mass_maze-v0")
    with pytest.raises(ValueError, match="Unknown collection policy"):
        OfflineDataset.collect(env, 10, policy="curiosity")
    with pytest.raises(ValueError, match="action space in"):
        RNDExplorer(gym.make("Pendulum-v1"))
    env.close()


def test_cli_collect_rnd(tmp_path):
    out = tmp_path / "rnd"
    assert main(["collect", "--env", "SC/point_mass_maze-v0", "--steps", "300", "--policy", "rnd", "--seed", "0",
                 "--out", str(out)]) == 0
    data = OfflineDataset.load(out)
    x, y = data.observation_rows[0, :2]
    assert len(data) == 300 and x < 0 < y  # rnd collects from the URLB start

