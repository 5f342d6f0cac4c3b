"""The feature oracle trains on SC's own reward phi(s').w, the mean reward per cluster (Eq. 10), and its report
puts it beside SC and the oracle's curve (benchmarks/studies/feature_oracle.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "studies"))
import feature_oracle as fo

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


def test_the_reward_is_the_mean_task_reward_of_each_transitions_cluster(saved: tuple[Path, Path]) -> None:
    data = OfflineDataset.load(saved[1])
    model = SCTD3.load(saved[0], dataset=data, device="cpu")
    rewards, w = fo.feature_rewards(model, TASK, seed=3)
    samples = reward_sample_indices(len(data), fo.N_REWARD_SAMPLES, 3)  # the evaluation's draw at seed 3
    cells, task_rewards = model.cluster(data.next_observations), data.relabel(TASK)
    for cell in np.unique(cells[samples]):
        mine = samples[cells[samples] == cell]
        assert w[cell] == pytest.approx(task_rewards[mine].mean(), abs=1e-5)  # unnormalised: the task's units
    np.testing.assert_allclose(rewards, w[cells], atol=1e-6)
    assert rewards.std() > 0  # the clusters tell the reward's levels apart


def test_run_writes_each_point_and_the_report_sets_the_oracle_beside(saved: tuple[Path, Path], tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fo, "RESULTS", tmp_path / "results")
    monkeypatch.setattr(fo, "CURVE_RESULTS", tmp_path / "curves")
    monkeypatch.setattr(fo, "EPISODES", 1)
    record = fo.run(MAZE, saved[0], saved[1], seed=0, steps=20, eval_every=10, label="tiny", logs=tmp_path / "logs",
                    tasks=[TASK])
    assert json.loads((tmp_path / "results" / "tiny.json").read_text()) == json.loads(json.dumps(record))
    assert [p["step"] for p in record["points"]] == [10, 20]
    assert record["model_steps"] == 30 and list(record["sc"]) == [TASK]
    assert all(np.isfinite(p["feature_oracle"][TASK]["return"]) for p in record["points"])
    corr = record["reward_fit"][TASK]["corr_with_task"]
    assert corr is not None and -1 <= corr <= 1

    write_json(tmp_path / "curves" / "point_mass_maze-oracle-seed0.json",
               {"points": [{"step": 10, "agents": {"oracle": {TASK: {"return": 123.0}}}}]})
    table = fo.report()
    row = next(line for line in table.splitlines() if line.startswith(f"| {TASK} |"))
    first, second = record["points"]
    assert row.endswith(f"| {first['feature_oracle'][TASK]['return']:.0f} | 123 "
                        f"| {second['feature_oracle'][TASK]['return']:.0f} |  |")  # no oracle point at 20
