"""OfflineDataset: collection, ExORL save/load, Minari, and every bad input (its SB3 buffer: test_buffer.py)."""

import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sc_envs
from sb3_sc import DatasetError, OfflineDataset


def test_collect_structure(maze_dataset):
    d = maze_dataset
    assert len(d) == 2_500 and d.n_episodes == 3
    np.testing.assert_array_equal(d.episode_lengths, [1000, 1000, 500])
    assert d.observations.shape == (2_500, 4) and d.actions.shape == (2_500, 2) and d.physics.shape == (2_500, 4)
    # (s, s') chain inside an episode; the physics of s' gives its observation (maze: obs = qpos, qvel)
    np.testing.assert_array_equal(d.observations[1:1000], d.next_observations[:999])
    np.testing.assert_allclose(d.physics, d.next_observations, atol=1e-6)
    assert d.timeouts.sum() == 3 and d.timeouts[999] and d.timeouts[-1] and (d.discounts == 1).all()
    np.testing.assert_array_equal(d.action_rows[d.row_starts], 0)
    assert np.abs(d.actions).max() <= 1


def test_collect_is_reproducible_and_policies_differ():
    env = gym.make("SC/point_mass_maze-v0")
    a = OfflineDataset.collect(env, 300, policy="random", seed=3, progress_bar=False)
    b = OfflineDataset.collect(env, 300, policy="random", seed=3, progress_bar=False)
    c = OfflineDataset.collect(env, 300, policy="ou", seed=3, progress_bar=False)
    np.testing.assert_array_equal(a.observation_rows, b.observation_rows)
    np.testing.assert_array_equal(a.action_rows, b.action_rows)
    assert a.digest() == b.digest() != c.digest()
    b.observation_rows[5, 0] += 1e-6  # one value of one row: other data
    assert b.digest() != a.digest()
    # OU noise is temporally correlated, uniform noise is not
    corr = [np.corrcoef(x.actions[:-1, 0], x.actions[1:, 0])[0, 1] for x in (a, c)]
    assert abs(corr[0]) < 0.2 and corr[1] > 0.7
    with pytest.raises(ValueError, match="Unknown collection policy"):
        OfflineDataset.collect(env, 10, policy="curiosity")


@pytest.mark.parametrize("policy", ["random", "ou"])
def test_collect_draws_actions_over_the_envs_own_bounds(policy):
    """Pendulum's torque is in [-2, 2]: random and OU data cover it (not [-1, 1], half its range)."""
    data = OfflineDataset.collect(gym.make("Pendulum-v1"), 1_000, policy=policy, seed=0, progress_bar=False)
    assert -2.0 <= data.actions.min() < -1.5 and 1.5 < data.actions.max() <= 2.0


def test_collect_refuses_spaces_it_cannot_act_in():
    with pytest.raises(ValueError, match=r"collect needs a Box action space \(continuous actions\), got Discrete"):
        OfflineDataset.collect(gym.make("CartPole-v1"), 10, progress_bar=False)
    unbounded = gym.make("Pendulum-v1")
    unbounded.action_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    with pytest.raises(ValueError, match="policy 'random' draws actions within the env's bounds"):
        OfflineDataset.collect(unbounded, 10, progress_bar=False)


def test_collect_takes_its_old_argument_name_with_a_warning():
    env = gym.make("SC/point_mass_maze-v0")
    with pytest.warns(FutureWarning, match=r"collect\(n_steps=...\) is deprecated: pass n_transitions=...") as caught:
        old = OfflineDataset.collect(env, n_steps=50, seed=1, progress_bar=False)
    assert caught[0].filename == __file__
    assert old.digest() == OfflineDataset.collect(env, n_transitions=50, seed=1, progress_bar=False).digest()
    with pytest.raises(ValueError, match="n_steps and n_transitions both given"):
        OfflineDataset.collect(env, 50, n_steps=50)
    with pytest.raises(TypeError, match="missing the argument 'n_transitions'"):
        OfflineDataset.collect(env)


def test_collect_uniform_reset_default_for_mazes():
    env = gym.make("SC/point_mass_maze-v0")
    d = OfflineDataset.collect(env, 5_000, seed=0, progress_bar=False)
    starts = d.observation_rows[d.row_starts, :2]
    assert (starts[:, 0] > 0).any() or (starts[:, 1] < 0).any(), "starts outside the URLB top-left room"
    urlb = OfflineDataset.collect(env, 3_000, seed=0, reset="urlb", progress_bar=False)
    s = urlb.observation_rows[urlb.row_starts, :2]
    assert (s[:, 0] <= -0.15).all() and (s[:, 1] >= 0.15).all()


def test_relabel(maze_dataset):
    r = maze_dataset.relabel("goal_00")
    xy = maze_dataset.physics[:, :2]
    d = np.linalg.norm(xy - np.array([-0.15, 0.15]), axis=1)
    expected = np.where(d <= 0.03, 1.0, 10 ** (-(((d - 0.03) / 0.03) ** 2)))
    assert r.dtype == np.float32 and r.shape == (len(maze_dataset),)
    np.testing.assert_allclose(r, expected, atol=1e-6)
    with pytest.raises(ValueError, match="Unknown point_mass_maze task 'goal_99'"):
        maze_dataset.relabel("goal_99")


def test_relabel_dmc_equals_collection_reward():
    env = gym.make("SC/cheetah-v0", task="run")
    d = OfflineDataset.collect(env, 200, seed=0, progress_bar=False)
    np.testing.assert_allclose(d.relabel("run"), d.reward_rows[d.next_rows], atol=1e-6)


def test_save_load_exact(maze_dataset, tmp_path):
    maze_dataset.save(tmp_path / "maze")
    files = sorted((tmp_path / "maze" / "buffer").glob("*.npz"))
    assert [f.stem.split("_")[1:] for f in files] == [["0", "1000"], ["1", "1000"], ["2", "500"]]
    loaded = OfflineDataset.load(tmp_path / "maze")
    assert loaded.domain == "point_mass_maze"
    for name in ("observation_rows", "action_rows", "discount_rows", "physics_rows", "reward_rows",
                 "episode_lengths"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(maze_dataset, name))
    np.testing.assert_array_equal(loaded.next_observations, maze_dataset.next_observations)
    with pytest.raises(FileExistsError):
        maze_dataset.save(tmp_path / "maze")
    maze_dataset.save(tmp_path / "maze", overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["maze"], "no temporary folders left behind"


def write_exorl_episode(buffer: Path, idx: int, length: int, rng, obs_dim=4, act_dim=2, state_dim=4, **override):
    """One episode file as the URLB/ExORL writer makes it."""
    arrays = {
        "observation": rng.standard_normal((length + 1, obs_dim)).astype(np.float32),
        "action": np.concatenate([np.zeros((1, act_dim)), rng.uniform(-1, 1, (length, act_dim))]).astype(np.float32),
        "reward": np.concatenate([[[0.0]], rng.uniform(0, 1, (length, 1))]).astype(np.float32),
        "discount": np.ones((length + 1, 1), np.float32),
        "physics": rng.standard_normal((length + 1, state_dim)),
    }
    arrays.update(override)
    arrays = {k: v for k, v in arrays.items() if v is not None}
    path = buffer / f"20220101T000000_{idx}_{length}.npz"
    np.savez_compressed(path, **arrays)
    return path, arrays


def test_exorl_round_trip(tmp_path, rng):
    buffer = tmp_path / "datasets" / "point_mass_maze" / "rnd" / "buffer"
    buffer.mkdir(parents=True)
    originals = [write_exorl_episode(buffer, i, 50 + i, rng)[1] for i in range(3)]
    data = OfflineDataset.from_exorl(buffer.parent, "point_mass_maze", progress_bar=False)
    assert len(data) == 50 + 51 + 52 and data.domain == "point_mass_maze"
    ep = originals[1]
    s = data.episode_starts[1]
    np.testing.assert_array_equal(data.observations[s:s + 51], ep["observation"][:-1])  # (obs[i-1], a[i], obs[i])
    np.testing.assert_array_equal(data.actions[s:s + 51], ep["action"][1:])
    np.testing.assert_array_equal(data.next_observations[s:s + 51], ep["observation"][1:])
    np.testing.assert_array_equal(data.physics[s:s + 51], ep["physics"][1:])
    # what we write, ExORL reads: same keys, shapes, dtypes and values
    data.save(tmp_path / "copy")
    for written, original in zip(sorted((tmp_path / "copy" / "buffer").glob("*.npz")), originals):
        with np.load(written) as npz:
            assert set(npz.files) == set(original)
            for k, v in original.items():
                assert npz[k].dtype == v.dtype and npz[k].shape == v.shape
                np.testing.assert_array_equal(npz[k], v)


def test_minari_round_trip(maze_dataset, tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    maze_dataset.to_minari("sb3_sc/maze/test-v0")
    back = OfflineDataset.from_minari("sb3_sc/maze/test-v0")
    assert back.domain == "point_mass_maze"
    for name in ("observation_rows", "action_rows", "discount_rows", "physics_rows", "episode_lengths"):
        np.testing.assert_allclose(getattr(back, name), getattr(maze_dataset, name), atol=0)
    np.testing.assert_array_equal(back.timeouts, maze_dataset.timeouts)


# --- bad input --------------------------------------------------------------------------------


@pytest.fixture
def exorl_dir(tmp_path, rng):
    buffer = tmp_path / "ds" / "buffer"
    buffer.mkdir(parents=True)
    write_exorl_episode(buffer, 0, 20, rng)
    return buffer


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"physics": None}, "missing key\\(s\\) physics"),
        ({"observation": np.zeros((21, 4, 1), np.float32)}, "must be 2-D"),
        ({"observation": np.zeros((21, 5), np.float32)}, "has dim 5, domain SC/point_mass_maze-v0 needs 4"),
        ({"action": np.full((21, 2), "a")}, "dtype <U1"),
        ({"observation": np.full((21, 4), np.nan, np.float32)}, "NaN or inf"),
        ({"physics": np.full((21, 4), np.inf)}, "NaN or inf"),
        ({"discount": np.ones((15, 1), np.float32)}, "truncated episode file"),
    ],
)
def test_bad_episode_files_raise(exorl_dir, rng, override, message):
    path, _ = write_exorl_episode(exorl_dir, 1, 20, rng, **override)
    with pytest.raises(DatasetError, match=message) as err:
        OfflineDataset.from_exorl(exorl_dir.parent, "point_mass_maze", progress_bar=False)
    assert str(path) in str(err.value), "the error names the file"


def test_corrupt_empty_and_misnamed_files_raise(exorl_dir, tmp_path):
    bad = exorl_dir / "20220101T000000_1_20.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(DatasetError, match="corrupt npz") as err:
        OfflineDataset.load(exorl_dir.parent, domain="point_mass_maze")
    assert str(bad) in str(err.value)
    bad.unlink()
    (exorl_dir / "20220101T000000_1_0.npz").write_bytes(b"")
    with pytest.raises(DatasetError, match="empty episode"):
        OfflineDataset.load(exorl_dir.parent, domain="point_mass_maze")
    (exorl_dir / "20220101T000000_1_0.npz").unlink()
    (exorl_dir / "episode.npz").write_bytes(b"")
    with pytest.raises(DatasetError, match="name does not follow"):
        OfflineDataset.load(exorl_dir.parent, domain="point_mass_maze")
    empty = tmp_path / "nothing" / "buffer"
    empty.mkdir(parents=True)
    with pytest.raises(DatasetError, match="no episode files"):
        OfflineDataset.load(empty.parent)


def test_domain_mismatch_raises(maze_dataset, tmp_path):
    maze_dataset.save(tmp_path / "maze")
    with pytest.raises(DatasetError, match="needs 24"):
        OfflineDataset.from_exorl(tmp_path / "maze" / "buffer", "walker", progress_bar=False)
    with pytest.raises(DatasetError, match="does not match 'walker'"):
        OfflineDataset.load(tmp_path / "maze", domain="walker")


def test_inconsistent_dims_across_files_raise(exorl_dir, rng):
    write_exorl_episode(exorl_dir, 1, 20, rng, obs_dim=6)
    with pytest.raises(DatasetError, match="the first episode file needs 4"):
        OfflineDataset.load(exorl_dir.parent)


def test_failed_save_writes_nothing(maze_dataset, tmp_path, monkeypatch):
    calls = []

    def failing_savez(path, **arrays):
        calls.append(path)
        if len(calls) == 2:
            raise OSError("disk full")
        np.savez(path, **arrays)

    monkeypatch.setattr(np, "savez_compressed", failing_savez)
    with pytest.raises(OSError, match="disk full"):
        maze_dataset.save(tmp_path / "maze")
    assert os.listdir(tmp_path) == [], "no partial dataset and no temporary folder"


def test_in_memory_validation():
    with pytest.raises(DatasetError, match="NaN or inf"):
        OfflineDataset(np.full((3, 4), np.nan), np.zeros((3, 2)), np.ones(3), np.zeros((3, 4)), np.array([2]))
    with pytest.raises(DatasetError, match="episode lengths imply 4"):
        OfflineDataset(np.zeros((3, 4)), np.zeros((3, 2)), np.ones(3), np.zeros((3, 4)), np.array([3]))
    with pytest.raises(DatasetError, match="observation_rows has dim 5, walker needs 24"):
        OfflineDataset(np.zeros((3, 5)), np.zeros((3, 6)), np.ones(3), np.zeros((3, 18)), np.array([2]),
                       domain="walker")


def test_summary(maze_dataset):
    s = maze_dataset.summary()
    assert s["transitions"] == 2_500 and s["episodes"] == 3
    assert 0 < s["visited_free_fraction"] <= 1
    assert len(s["observation_min"]) == sc_envs.DOMAINS["point_mass_maze"].obs_dim


def test_saved_files_have_usual_permissions(maze_dataset, tmp_path):
    maze_dataset.save(tmp_path / "maze")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "maze").stat().st_mode & 0o777 == 0o777 & ~mask
    assert (tmp_path / "maze" / "meta.json").stat().st_mode & 0o777 == 0o666 & ~mask
