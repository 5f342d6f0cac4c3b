"""The feature oracle trains on SC's own reward phi(s').w, the mean reward per cluster (Eq. 10), as the oracle's
learning curve trains on the true reward, step for step; its report sets the two side by side
(benchmarks/studies/feature_oracle.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "studies"))
import feature_oracle as fo
import learning_curves as lc

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.datasets import reward_sample_indices
from sb3_sc.common.io import write_json

MAZE = "SC/point_mass_maze-v0"
TASK = "goal_12"  # a reward that varies over this small dataset


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("feature_oracle")
    data = OfflineDataset.collect(gym.make(MAZE), 2_000, policy="ou", seed=0, progress_bar=False)
    data.save(folder / "data")
    model = SCTD3("MlpPolicy", gym.make(MAZE), dataset=data, n_clusters=6, latent_dim=4, batch_size=32, seed=0,
                  policy_kwargs={"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32})
    model.learn(30)
    model.save(folder / "model.zip")
    return folder / "model.zip", folder / "data"


@pytest.fixture
def tiny(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Results, checkpoints and the oracle's curves under ``tmp_path``; 1 episode per task, a point every 10 steps."""
    for module, name, value in [(fo, "RESULTS", tmp_path / "results"), (fo, "FIT", tmp_path / "results" / "fit.json"),
                                (fo, "RUNS", tmp_path / "runs"),
                                (lc, "RESULTS", tmp_path / "curves"), (lc, "EPISODES", 1), (fo, "EVAL_EVERY", 10)]:
        monkeypatch.setattr(module, name, value)
    return tmp_path


def test_the_reward_is_the_mean_task_reward_of_each_transitions_cluster(saved: tuple[Path, Path],
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fo, "N_REWARD_SAMPLES", 500)  # a draw, not the whole dataset
    data = OfflineDataset.load(saved[1])
    model = SCTD3.load(saved[0], dataset=data, device="cpu")
    rewards, w = fo.feature_rewards(model, TASK, seed=3)
    samples = reward_sample_indices(len(data), 500, 3)  # the evaluation's draw at seed 3
    cells, task_rewards = model.cluster(data.next_observations), data.relabel(TASK)
    for cell in np.unique(cells[samples]):
        mine = samples[cells[samples] == cell]
        assert w[cell] == pytest.approx(task_rewards[mine].mean(), abs=1e-5)  # unnormalised: the task's units
    np.testing.assert_allclose(rewards, w[cells], atol=1e-6)
    assert rewards.std() > 0  # the clusters tell the reward's levels apart


def test_given_the_true_reward_it_is_the_oracles_curve(saved: tuple[Path, Path], tiny: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Everything but the reward is the curve's oracle: handed the true reward, the same returns to the bit."""
    data = OfflineDataset.load(saved[1])
    monkeypatch.setattr(fo, "feature_rewards", lambda model, task, seed: (data.relabel(task), None))
    out = fo.run(MAZE, saved[0], saved[1], seed=0, steps=20, label="true", tasks=(TASK,), allow_dirty=True)
    ours = [p["agents"] for p in json.loads(out.read_text())["points"]]

    trainer = lc.Trainer(lc.Curve(MAZE, "oracle", 20, 10, (TASK,)), data, 0, tiny / "ckpt", tiny / "logs")
    theirs = []
    for step in (10, 20):
        trainer.train_to(step)
        theirs.append(json.loads(json.dumps(lc.evaluate(trainer))))
    assert ours == theirs


def test_run_writes_each_point_and_the_report_sets_the_oracle_beside(saved: tuple[Path, Path], tiny: Path) -> None:
    out = fo.run(MAZE, saved[0], saved[1], seed=0, steps=20, label="tiny", tasks=(TASK,), allow_dirty=True)
    record = json.loads(out.read_text())
    assert [p["step"] for p in record["points"]] == [10, 20]
    assert record["model_steps"] == 30 and list(record["sc"]) == [TASK]
    assert 0 < record["explained_variance"][TASK] <= 1
    assert not (tiny / "runs" / "tiny" / "checkpoint").exists()  # complete: the checkpoint is removed

    first, second = (p["agents"]["oracle"][TASK]["return"] for p in record["points"])
    curve = {"dataset": {"digest": record["dataset"]["digest"]},
             "points": [{"step": 10, "agents": {"oracle": {TASK: {"return": 123.0}}}}]}
    write_json(tiny / "curves" / "point_mass_maze-oracle-seed0.json", curve)
    row = next(line for line in fo.report().splitlines() if line.startswith(f"| {TASK} |"))
    assert row.endswith(f"| {first:.0f} | 123 | {second:.0f} |  |")  # the curve has no point at 20
    write_json(tiny / "curves" / "point_mass_maze-oracle-seed0.json", {**curve, "dataset": {"digest": "other"}})
    row = next(line for line in fo.report().splitlines() if line.startswith(f"| {TASK} |"))
    assert row.endswith(f"| {first:.0f} |  | {second:.0f} |  |")  # other data: no oracle beside


@pytest.mark.usefixtures("tiny")
def test_fit_records_each_models_explained_variance_once(saved: tuple[Path, Path],
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fo, "N_REWARD_SAMPLES", 500)
    model_path, data_path = saved
    data = OfflineDataset.load(data_path)
    expected = fo.explained_variance(fo.feature_rewards(SCTD3.load(model_path, dataset=data, device="cpu"),
                                                        TASK, seed=1)[0], data.relabel(TASK))
    for _ in range(2):  # measuring a model again replaces its record
        fo.fit(MAZE, [model_path], data_path, seed=1)
    (record,) = json.loads(fo.FIT.read_text())
    assert record["model_steps"] == 30 and record["dataset"] == data.digest()
    assert record["explained_variance"][TASK] == pytest.approx(expected)
    assert f"| `{model_path}` | 1 | {data.digest()} | 30 |" in "\n".join(fo.fit_table())
