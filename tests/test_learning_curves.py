"""The learning-curve study resumes exactly: a run stopped at a point and resumed in new objects ends with
the same weights as one that went on, evaluating in between; points past an older checkpoint are kept to be
compared with their rerun (benchmarks/studies/learning_curves.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "studies"))
import learning_curves as lc

from sb3_sc import OfflineDataset
from sb3_sc.common.io import write_json
from sb3_sc.experiments.algorithms import train_oracle

MAZE = "SC/point_mass_maze-v0"
TINY_NETS = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
OVERRIDES = {
    "sc": {"n_clusters": 6, "latent_dim": 4, "batch_size": 32, "policy_kwargs": TINY_NETS},
    "fb": {"z_dim": 8, "batch_size": 32, "policy_kwargs": {"hidden_dim": 32, "branch_dim": 16,
                                                            "backward_hidden_dim": 32}},
    "oracle": {"batch_size": 32, "policy_kwargs": TINY_NETS},
}


@pytest.fixture(scope="module")
def data() -> OfflineDataset:
    return OfflineDataset.collect(gym.make(MAZE), 2_000, policy="ou", seed=0, progress_bar=False)


def weights(trainer: lc.Trainer) -> dict[str, torch.Tensor]:
    return {f"{name}/{key}": value for name, model in trainer.models.items()
            for key, value in model.policy.state_dict().items()}


@pytest.mark.parametrize(("algo", "levers"), [("sc", {}), ("sc", {"psi_sees_features": True}), ("fb", {}),
                                             ("oracle", {})])
def test_resumed_run_matches_an_uninterrupted_one(algo: str, levers: dict, data: OfflineDataset,
                                                  tmp_path: Path) -> None:
    curve = lc.Curve(MAZE, algo, steps=40, eval_every=20, tasks=("goal_00",), levers=levers)

    def trainer(folder: str) -> lc.Trainer:
        return lc.Trainer(curve, data, seed=0, folder=tmp_path / folder, logs=tmp_path / "logs",
                          overrides=OVERRIDES[algo])

    went_on = trainer("a")
    went_on.train_to(20)
    evaluated = lc.evaluate(went_on)
    (agent,) = evaluated
    assert agent == algo  # the oracle's TD3s report as "oracle"
    assert ("successor_mass" in evaluated[agent]["goal_00"]) == (algo == "fb")  # FB: F's total mass per task
    assert algo != "fb" or np.isfinite(evaluated[agent]["goal_00"]["successor_mass"])
    went_on.save()
    went_on.train_to(40)

    resumed = trainer("a")
    assert resumed.load() and resumed.step == 20
    resumed.train_to(40)
    ours, theirs = weights(went_on), weights(resumed)
    assert ours.keys() == theirs.keys()
    assert all(torch.equal(ours[k], theirs[k]) for k in ours), [k for k in ours if not torch.equal(ours[k], theirs[k])]
    assert not trainer("fresh").load()


@pytest.mark.parametrize("algo", ["sc", "oracle"])
def test_a_point_is_the_grids_job_trained_to_its_step(algo: str, data: OfflineDataset, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Trained in segments, evaluated in between, a curve's models at a step are those the grid's jobs train in
    one go to it: SC's one learn() call, and each task's oracle alone (its own random streams, whatever the other
    tasks)."""
    monkeypatch.setattr(lc, "EPISODES", 1)
    tasks = ("goal_00", "goal_05")
    curve = lc.Curve(MAZE, algo, steps=40, eval_every=20, tasks=tasks)
    segmented = lc.Trainer(curve, data, seed=0, folder=tmp_path / "ckpt", logs=tmp_path / "logs",
                           overrides=OVERRIDES[algo])
    for step in (20, 40):
        segmented.train_to(step)
        lc.evaluate(segmented)
    config = {**segmented.config, "n_timesteps": 40}
    if algo == "sc":
        alone = {"sc": lc.Trainer(curve, data, seed=0, folder=tmp_path / "b", logs=tmp_path / "logs",
                                  overrides=OVERRIDES["sc"]).models["sc"].learn(40)}
    else:
        alone = {task: train_oracle(MAZE, data, task, config, 0, tmp_path / "alone" / task, device="cpu")
                 for task in reversed(tasks)}
    for name, model in alone.items():
        ours, theirs = segmented.models[name].policy.state_dict(), model.policy.state_dict()
        assert all(torch.equal(ours[k], theirs[k]) for k in ours), name
    if algo == "oracle":  # a checkpoint of oracles that shared one stream cannot go on as the grid's
        segmented.save()
        state = torch.load(tmp_path / "ckpt" / "state.pt", weights_only=False)
        torch.save({k: v for k, v in state.items() if k != "streams"}, tmp_path / "ckpt" / "state.pt")
        with pytest.raises(SystemExit, match="shared one random stream"):
            lc.Trainer(curve, data, seed=0, folder=tmp_path / "ckpt", logs=tmp_path / "logs",
                       overrides=OVERRIDES[algo]).load()


def test_a_save_killed_midway_leaves_the_checkpoint_before_it(data: OfflineDataset, tmp_path: Path) -> None:
    """The models of a step are named by it and the state names its step: a kill after the new models were
    written but before the state resumes from the old checkpoint, whole; other data are refused."""
    curve = lc.Curve(MAZE, "sc", steps=40, eval_every=20, tasks=("goal_00",))
    trainer = lc.Trainer(curve, data, seed=0, folder=tmp_path / "ckpt", logs=tmp_path / "logs",
                         overrides=OVERRIDES["sc"])
    trainer.train_to(20)
    trainer.save()
    at_20 = {k: v.clone() for k, v in weights(trainer).items()}  # state_dict shares the live tensors
    (tmp_path / "ckpt" / "sc-20.zip").rename(tmp_path / "ckpt" / "sc.zip")  # the layout before step names
    older = lc.Trainer(curve, data, seed=0, folder=tmp_path / "ckpt", logs=tmp_path / "logs",
                       overrides=OVERRIDES["sc"])
    assert older.load() and all(torch.equal(at_20[k], v) for k, v in weights(older).items())
    (tmp_path / "ckpt" / "sc.zip").rename(tmp_path / "ckpt" / "sc-20.zip")
    trainer.train_to(40)
    trainer.models["sc"].save(tmp_path / "ckpt" / "sc-40.zip")  # killed here: the state still names step 20
    resumed = lc.Trainer(curve, data, seed=0, folder=tmp_path / "ckpt", logs=tmp_path / "logs",
                         overrides=OVERRIDES["sc"])
    assert resumed.load() and resumed.step == 20
    assert all(torch.equal(at_20[k], v) for k, v in weights(resumed).items())
    resumed.train_to(40)
    resumed.save()
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == ["sc-40.zip", "state.pt"]
    other = OfflineDataset.collect(gym.make(MAZE), 2_000, policy="random", seed=0, progress_bar=False)
    with pytest.raises(SystemExit, match="was trained on dataset"):
        lc.Trainer(curve, other, seed=0, folder=tmp_path / "ckpt", logs=tmp_path / "logs",
                   overrides=OVERRIDES["sc"]).load()
    resumed.remove()
    assert not (tmp_path / "ckpt").exists()


def test_a_restart_from_0_keeps_every_earlier_point_to_compare_with() -> None:
    """A run whose checkpoint is gone moves its points to previous, merged by step with older ones there."""
    record = {"points": [{"step": s, "agents": "new"} for s in (10, 20, 30)],
              "previous": [{"step": s, "agents": "old"} for s in (10, 20, 30, 40, 50)]}
    lc.keep_points_to(record, 0)
    assert record["points"] == []
    assert [(p["step"], p["agents"]) for p in record["previous"]] == [(10, "new"), (20, "new"), (30, "new"),
                                                                       (40, "old"), (50, "old")]


def test_points_past_the_checkpoint_move_to_previous() -> None:
    record = {"points": [{"step": s, "agents": s} for s in (10, 20, 30, 40)],
              "previous": [{"step": 30, "agents": "older"}, {"step": 50, "agents": "older"}]}
    kept = lc.keep_points_to(record, 20)
    assert [p["step"] for p in kept] == [10, 20] and record["points"] is kept
    assert [(p["step"], p["agents"]) for p in record["previous"]] == [(30, 30), (40, 40), (50, "older")]
    lc.keep_points_to(record, 20)  # nothing past the checkpoint any more: previous stays
    assert [p["step"] for p in record["previous"]] == [30, 40, 50]


def test_report_tables_every_run_and_plots_the_variants_beside_the_mean(tmp_path: Path) -> None:
    """The README has one row per run and agent, walker's cells with their share of the same step's oracle,
    and the figure is written; a maze variant sits beside maze-sc's mean over seeds."""
    def record(curve: str, algo: str, env_id: str, seed: int, agents: dict[str, float]) -> dict:
        def tasks(value: float) -> dict:
            names = ("goal_00", "goal_01") if env_id == MAZE else ("stand", "walk")
            return {t: {"return": value, "success": value / 100 if env_id == MAZE else None} for t in names}
        points = [{"step": step, "commit": "a" * 40, "dirty": False, "machine": "test",
                   "agents": {a: tasks(v * step / 20_000) for a, v in agents.items()}} for step in (10_000, 20_000)]
        return {"curve": curve, "algo": algo, "env_id": env_id, "seed": seed, "dataset": {"digest": "d"},
                "config": {"gamma": 0.99}, "points": points}

    runs = [record("maze-sc", "sc", MAZE, s, {"sc": 30.0 + s, "plan": 90.0}) for s in (0, 1)]
    runs += [record("maze-sc-psi-phi", "sc", MAZE, 0, {"sc": 10.0}),
             record("walker-sc", "sc", "SC/walker-v0", 0, {"sc": 100.0}),
             record("walker-oracle", "oracle", "SC/walker-v0", 0, {"oracle": 200.0})]
    for r in runs:
        write_json(tmp_path / f"{r['curve']}-seed{r['seed']}.json", r)
    lc.report(tmp_path)
    readme = (tmp_path / "README.md").read_text()
    rows = [line for line in readme.splitlines() if line.startswith("| ") and not line.startswith("| run")]
    assert len(rows) == 7  # maze-sc: two seeds x (sc, plan); one row for each other run
    assert "| walker-sc s0 | sc | 50 (50%) | 100 (50%) |" in readme
    assert "| maze-sc-psi-phi s0 | sc | 5% | 10% |" in readme
    assert (tmp_path / "curves.png").stat().st_size > 0


def test_the_curves_end_is_the_mean_share_of_its_last_points() -> None:
    """A walker agent's end-of-curve share averages its last five points' shares of the oracle, seed by seed."""
    def points(agent: str, returns: list[float]) -> list[dict]:
        return [{"step": 10_000 * (i + 1), "agents": {agent: {"stand": {"return": r}, "walk": {"return": r}}}}
                for i, r in enumerate(returns)]

    oracle = {p["step"]: p["agents"]["oracle"] for p in points("oracle", [100.0] * 6)}
    runs = [{"curve": "walker-sc", "algo": "sc", "env_id": "SC/walker-v0", "seed": seed,
             "points": points("sc", [10.0, 50.0, 60.0, 70.0, 80.0, 90.0 + seed])} for seed in (0, 1)]
    runs.append({"curve": "walker-sc", "algo": "sc", "env_id": "SC/walker-v0", "seed": 2,  # no oracle, one point
                 "points": points("sc", [1.0])})
    (line, blank) = lc.end_shares(runs, {0: oracle, 1: oracle})
    assert line == ("- walker-sc sc, share of the oracle at the curve's end (mean of its last 5 points' shares): "
                    "s0 70% (20k-60k); s1 70% (20k-60k); mean over 2 seeds 70%.") and blank == ""
