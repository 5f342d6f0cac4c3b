"""The zero-shot grid runner: bootstrap intervals against rliable, job keys, resuming, failures, backends."""

import hashlib
import json
import os
import subprocess
import time
from collections import deque
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import TD3

import sb3_sc
from sb3_sc import SCTD3, OfflineDataset, cli
from sb3_sc.common.machine import cpu_name, machine_line
from sb3_sc.experiments import (
    backends,
    evaluate_job,
    execute,
    fit_oracle,
    make_jobs,
    oracle_model,
    run_zero_shot,
    scores,
    train_oracle,
)
from sb3_sc.experiments import grid as grid_module
from sb3_sc.experiments.algorithms import ALGORITHMS, Algorithm, UniformRandomAgent, sctd3_config, sweep
from sb3_sc.experiments.grid import check_reproduce
from sb3_sc.experiments.grid_report import build_report
from sb3_sc.experiments.provenance import file_digest, git_revision, revision_label
from sb3_sc.exploration import URLBTD3Policy
from sb3_sc.zoo import RUN_KEYS, parse_hyperparams

# Scores of two algorithms on 4 tasks (rows: runs/seeds), with the rliable 1.2.0 numbers below. Made in a
# throwaway venv where rliable imports (pandas 2.3.3 beside arch 7.2.0, numpy 2.4) by
#   np.random.seed(seed); rliable.library.get_interval_estimates(scores, func)   # reps=50000, percentile
# with func = aggregate_mean / aggregate_iqm (wrapped in np.array([...])) and probability_of_improvement.
X = np.array([[0.91, 0.42, 0.65, 0.12], [0.75, 0.55, 0.30, 0.20], [0.88, 0.61, 0.48, 0.05]])
Y = np.array([[0.70, 0.50, 0.20, 0.10], [0.80, 0.35, 0.25, 0.15], [0.60, 0.45, 0.52, 0.02],
              [0.72, 0.40, 0.33, 0.09], [0.66, 0.58, 0.41, 0.11]])
RLIABLE = [  # (statistic, scores, seed, (point, low, high))
    (scores.aggregate_mean, (X,), 0, (0.49333333333333335, 0.44083333333333335, 0.5458333333333333)),
    (scores.aggregate_iqm, (X,), 0, (0.5016666666666666, 0.4116666666666666, 0.5916666666666667)),
    (scores.aggregate_iqm, (Y,), 1, (0.399, 0.34, 0.462)),
    (scores.probability_of_improvement, (X, Y), 0, (0.7666666666666666, 0.5666666666666667, 0.9333333333333333)),
]


@pytest.mark.parametrize("statistic, data, seed, expected", RLIABLE)
def test_bootstrap_matches_rliable(statistic, data, seed, expected):
    e = scores.stratified_bootstrap(statistic, *data, seed=seed)
    assert (e.value, e.low, e.high) == pytest.approx(expected, abs=1e-12)


def test_statistics_on_known_scores():
    s = np.array([[1.0, 2.0], [3.0, 10.0]])
    assert scores.aggregate_mean(s) == 4.0
    assert scores.aggregate_iqm(np.arange(8.0).reshape(4, 2)) == 3.5  # the middle four of 0..7
    assert scores.probability_of_improvement(s, s) == 0.5  # ties and symmetric wins
    assert scores.probability_of_improvement(s + 100, s) == 1.0


def test_statistics_read_past_missing_runs():
    nan = np.nan
    s = np.array([[1.0, 5.0], [3.0, nan], [8.0, nan]])  # task 1 has one run of three
    assert scores.aggregate_mean(s) == pytest.approx((4.0 + 5.0) / 2)
    assert scores.aggregate_iqm(np.array([[0.0, 1.0], [2.0, 3.0], [nan, 4.0], [nan, 5.0]])) == 2.5  # middle of 0..5
    y = np.array([[2.0, 4.0], [nan, 6.0]])
    assert scores.probability_of_improvement(s, y) == pytest.approx((2 / 3 + 1 / 2) / 2)  # task 1: beats 4, not 6


def test_bootstrap_resamples_each_task_from_its_own_runs():
    nan = np.nan
    ragged = np.array([[1.0, 5.0], [2.0, nan], [3.0, nan]])
    e = scores.stratified_bootstrap(scores.aggregate_mean, ragged, reps=2000)
    # task 1's single run never varies; task 0's mean stays in [1, 3]
    assert e.value == pytest.approx(3.5) and 3.0 <= e.low < e.value < e.high <= 4.0
    shuffled = ragged[[1, 0, 2]]  # where the missing runs sit changes nothing
    assert scores.stratified_bootstrap(scores.aggregate_mean, shuffled, reps=2000) == e
    with pytest.raises(ValueError, match=r"tasks \[1\] have none"):
        scores.stratified_bootstrap(scores.aggregate_mean, np.array([[1.0, nan], [2.0, nan]]))


def test_report_keeps_every_finished_seed():
    """A task with fewer finished seeds leaves the others' seeds in the aggregate (it used to drop them)."""
    def result(algo, task, seed, value):
        return {"job": {"algo": algo, "env_id": "SC/walker-v0", "seed": seed}, "commit": None, "dirty": False,
                "key": f"{algo}{task}{seed}", "tasks": {task: {"return": value, "success": None}}}

    results = [result("oracle", t, s, 100.0) for t in ("stand", "walk") for s in (0, 1, 2)]
    results += [result("sc", "stand", s, v) for s, v in ((0, 10.0), (1, 50.0), (2, 90.0))]
    results.append(result("sc", "walk", 0, 40.0))
    aggregate = build_report(results, ["sc", "oracle"], reps=500)["aggregates"]["walker"]["sc"]["oracle"]
    assert (aggregate["tasks"], aggregate["seeds"], aggregate["runs"], aggregate["min_seeds"]) == (2, 3, 4, 1)
    assert aggregate["mean"]["value"] == pytest.approx((0.5 + 0.4) / 2)
    apart = [result("sc", "stand", 0, 10.0), result("sc", "walk", 2, 40.0)]  # each task its own one seed
    shape = build_report(results[:6] + apart, ["sc", "oracle"], reps=500)["aggregates"]["walker"]["sc"]["oracle"]
    assert (shape["seeds"], shape["min_seeds"]) == (1, 1)  # the most seeds a task has, not the seeds' union


def test_report_command_reruns_the_grid_where_it_lies_and_one_seed_has_no_interval():
    from sb3_sc.experiments.grid_report import _fmt, command
    settings = {"envs": ["SC/walker-v0"], "algos": ["sc@learning_rate=0.001", "oracle"], "seeds": [0], "preset": "cpu",
                "episodes": 2, "tasks": ["stand"], "overrides": {}, "reps": 500, "out": "my results",
                "runs": "runs/zero_shot", "data": "data/zero_shot"}
    assert command(settings) == ("sb3-sc experiment zero-shot --envs SC/walker-v0 --algos sc@learning_rate=0.001 "
                                 "oracle --seeds 0 --preset cpu --episodes 2 --tasks stand --out 'my results' "
                                 "--reps 500")
    assert _fmt({"value": 0.5, "low": 0.5, "high": 0.5}, 100, 0, interval=False) == "50"


def test_report_numbers_have_no_negative_zero():
    from sb3_sc.experiments.grid_report import _fmt
    assert _fmt({"value": -0.001, "low": -0.004, "high": 0.3}, 100, 0) == "0 [0, 30]"
    assert _fmt({"value": -0.2, "low": -0.3, "high": 0.0}, 1, 1) == "-0.2 [-0.3, 0.0]"


def test_bootstrap_rejects_bad_shapes():
    with pytest.raises(ValueError, match="same tasks"):
        scores.stratified_bootstrap(scores.probability_of_improvement, X, Y[:, :3])


# --- the runner --------------------------------------------------------------------------------

MAZE = "SC/point_mass_maze-v0"
TINY = ["n_timesteps:20", "batch_size:32", "dataset:{steps: 1500, policy: ou}", "n_clusters:4", "latent_dim:4",
        "policy_kwargs:{hidden_dim: 16, branch_dim: 8, encoder_hidden_dim: 16}"]


def _grid(tmp_path, **kwargs):
    """A tiny grid: the maze, one task, one episode, a shared dataset folder."""
    return {"envs": [MAZE], "seeds": [0, 1], "overrides": parse_hyperparams(TINY), "tasks": ["reach_top_left"],
            "episodes": 1, "reps": 200, "data": tmp_path / "data", "out": tmp_path / "out", "runs": tmp_path / "runs",
            "allow_dirty": True, **kwargs}  # the tests run from a developer's tree too


def _broken(job, data, out, device):
    raise RuntimeError("injected failure")


def test_runner_survives_a_failing_job_and_skips_finished_ones(tmp_path, monkeypatch):
    monkeypatch.setitem(ALGORITHMS, "broken", Algorithm(sctd3_config(), _broken))
    grid = _grid(tmp_path)
    first = run_zero_shot(algos=["sf-lap", "broken"], **grid)
    assert sorted(f["job"].split("/")[1] for f in first["failed"]) == ["broken", "broken"]
    assert all(f["error"] == "RuntimeError: injected failure" for f in first["failed"])
    assert "injected failure" in (tmp_path / "runs" / first["failed"][0]["job"] / "error.txt").read_text()
    done = first["tasks"]["point_mass_maze"]["reach_top_left"]
    assert done["sf-lap"]["seeds"] == [0, 1] and "broken" not in done
    finished = {p: p.stat().st_mtime_ns for p in (tmp_path / "out" / "jobs").rglob("*.json")}
    assert len(finished) == 2 and (tmp_path / "runs" / first["runs"][0]["domain"]).is_dir()

    second = run_zero_shot(algos=["sf-lap", "oracle"], jobs=2, **grid)  # the oracle's jobs in 2 worker processes
    assert {p: p.stat().st_mtime_ns for p in finished} == finished  # sf-lap's finished jobs were skipped
    assert len(list((tmp_path / "out" / "jobs").rglob("*.json"))) == 4 and not second["failed"]
    again = second["tasks"]["point_mass_maze"]["reach_top_left"]
    assert again["sf-lap"]["return"] == done["sf-lap"]["return"]
    assert again["oracle"]["seeds"] == [0, 1]
    assert all(len(r["commit"]) == 40 for r in second["runs"])  # the commit each job ran at
    digest = OfflineDataset.load(next((tmp_path / "data").iterdir())).digest()
    assert {r["dataset_digest"] for r in second["runs"]} == {digest}  # the data each job trained on
    md = (tmp_path / "out" / "zero_shot.md").read_text()
    assert "| reach_top_left |" in md and "sf-lap" in md and "% oracle" in md
    assert f"point_mass_maze: `{digest}` (4 jobs)" in md
    assert {r["machine"]["cpu"] for r in second["runs"]} == {cpu_name()}  # the machine each job ran on
    assert {r["machine"]["threads"] for r in second["runs"]} == {1}
    assert {r["machine"]["device"] for r in second["runs"]} == {"cpu"}  # "auto" resolved here
    assert f"Machines: {machine_line(second['runs'][0]['machine'])} (4 jobs)" in md
    assert "Stale results" not in md
    finished_job = next(iter(finished))
    (finished_job.parent / (finished_job.name[: -len("0123456789ab.json")] + "0123456789ab.json")).write_text("{}")
    stale = run_zero_shot(algos=["sf-lap", "oracle"], report_only=True, **grid)  # as if a preset value had changed
    assert len(stale["settings"]["jobs"]["stale"]) == 1
    assert "**Stale results left out**: 1 result files" in (tmp_path / "out" / "zero_shot.md").read_text()

    cli.main(["experiment", "zero-shot", "--envs", "point_mass_maze", "--algos", "sf-lap", "oracle",
              "--seeds", "0", "1", "--tasks", "reach_top_left", "--episodes", "1", "--reps", "200",
              "--out", str(tmp_path / "out"), "--runs", str(tmp_path / "runs"), "--data", str(tmp_path / "data"),
              "--hyperparams", *TINY])
    assert {p: p.stat().st_mtime_ns for p in finished} == finished  # the CLI resolves the same job keys


def _exits(job, data, out, device):
    raise SystemExit(3)  # as a library that calls sys.exit


def test_a_job_that_exits_fails_alone(tmp_path, monkeypatch):
    monkeypatch.setitem(ALGORITHMS, "exits", Algorithm(sctd3_config(), _exits))
    report = run_zero_shot(algos=["exits", "random"], **_grid(tmp_path, seeds=[0]))
    assert [f["error"] for f in report["failed"]] == ["SystemExit: 3"]
    assert report["tasks"]["point_mass_maze"]["reach_top_left"]["random"]["seeds"] == [0]


def _dies_on_seed_0(job, data, device, threads):
    """A worker that dies without returning (as one killed for memory) on seed 0's job; the others start
    late, so that the pool is seen broken before one of them could finish and let seed 2 into it."""
    if job.seed == 0:
        os._exit(1)
    time.sleep(3)
    return execute(job, data, device, threads)


def test_a_dead_worker_fails_its_job_and_the_queued_jobs_still_run(tmp_path, monkeypatch):
    monkeypatch.setattr(backends, "execute", _dies_on_seed_0)  # pickled by name: the spawned workers import it
    report = run_zero_shot(algos=["sf-lap"], jobs=2, **_grid(tmp_path, seeds=[0, 1, 2]))
    died = {f["job"].split("/")[2].split("-")[0] for f in report["failed"]}
    assert "seed0" in died and "seed2" not in died  # seed 1 ran beside it: it may have gone down with the pool
    assert all(f["error"].startswith("its worker process died") for f in report["failed"])
    finished = report["tasks"]["point_mass_maze"]["reach_top_left"]["sf-lap"]["seeds"]
    assert 2 in finished and sorted(finished + [int(s[4:]) for s in died]) == [0, 1, 2]  # no job lost


class _PoolThatBreaksAfter:
    """Takes ``accepts`` jobs (each done at once, returning its seed), then refuses them as a pool whose worker
    died before any of its futures said so."""

    def __init__(self, accepts: int):
        self.accepts = accepts

    def submit(self, fn, job, *args):
        if not self.accepts:
            raise BrokenProcessPool("a worker died")
        self.accepts -= 1
        future = Future()
        future.set_result(job.seed)
        return future


def test_a_pool_found_broken_on_submit_keeps_the_job_for_the_next_pool():
    queue = deque(SimpleNamespace(seed=seed, env_id="maze") for seed in range(3))
    outputs = []
    backends._run_until_broken(_PoolThatBreaksAfter(1), queue, {"maze": "data"}, outputs.append, 2, "cpu")
    assert outputs == [0] and [job.seed for job in queue] == [1, 2]


class _PoolThatCannotReturn:
    """Every job's output fails to come back (as one that does not pickle)."""

    def submit(self, fn, job, *args):
        future = Future()
        future.set_exception(TypeError("cannot pickle"))
        return future


def test_an_output_that_cannot_come_back_fails_its_job_and_the_others_go_on():
    queue = deque(SimpleNamespace(seed=seed, env_id="maze") for seed in range(3))
    outputs = []
    backends._run_until_broken(_PoolThatCannotReturn(), queue, {"maze": "data"}, outputs.append, 2, "cpu")
    assert sorted(o.job.seed for o in outputs) == [0, 1, 2] and not queue  # as they finish: any order
    assert all("TypeError: cannot pickle" in o.error and "could not hand back" in o.error for o in outputs)


def test_the_random_reference_acts_uniformly_and_runs_in_the_grid(tmp_path):
    space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    first, _ = UniformRandomAgent(space, seed=4).predict(np.zeros((500, 7)))
    assert first.shape == (500, 3) and first.dtype == np.float32 and np.abs(first).max() <= 1.0
    assert abs(first.mean()) < 0.05 and first.std() == pytest.approx(1 / np.sqrt(3), abs=0.03)
    assert np.array_equal(UniformRandomAgent(space, seed=4).predict(np.zeros((500, 7)))[0], first)
    one, _ = UniformRandomAgent(space, seed=4, obs_dim=7).predict(np.zeros(7))  # one observation, one action
    assert one.shape == (3,) and np.array_equal(one, first[0])
    report = run_zero_shot(algos=["random"], **_grid(tmp_path))
    random = report["tasks"]["point_mass_maze"]["reach_top_left"]["random"]
    assert random["seeds"] == [0, 1] and not report["failed"]
    assert make_jobs([MAZE], ["random"], [0], overrides={"n_timesteps": 99})[0].config == {"n_timesteps": 0}


def test_the_grid_runs_any_gymnasium_env_on_its_own_reward_or_goals(tmp_path):
    """An env sb3-sc names no tasks for: its auto preset, one task (its own reward; a goal env's own goals),
    the oracle on the reward its data recorded where there is one reward (none on a goal env), FB and the
    goal reacher left out; raw returns and success, no normalisation."""
    tiny = parse_hyperparams(["n_timesteps:10", "batch_size:32", "dataset:{steps: 600, policy: random}",
                              "n_clusters:4", "latent_dim:4",
                              "policy_kwargs:{hidden_dim: 16, branch_dim: 8, encoder_hidden_dim: 16}"])
    envs = ["Pendulum-v1", "SCTest/GoalPoint-v0"]
    jobs = make_jobs(envs, ["sc", "fb", "goal", "oracle", "random"], [0], overrides=tiny, episodes=1)
    assert {(j.env_id, j.algo) for j in jobs} == {("Pendulum-v1", "sc"), ("Pendulum-v1", "oracle"),
                                                   ("Pendulum-v1", "random"), (envs[1], "sc"), (envs[1], "random")}
    assert {j.preset for j in jobs} == {"auto"} and {j.tasks for j in jobs} == {("own",)}
    assert next(j for j in jobs if j.algo == "sc").config["gamma"] == pytest.approx(0.95)  # 200-step episodes
    report = run_zero_shot(envs, ["sc", "oracle", "random"], [0], overrides=tiny, episodes=1, reps=200,
                           data=tmp_path / "data", out=tmp_path / "out", runs=tmp_path / "runs", allow_dirty=True)
    assert not report["failed"] and report["settings"]["jobs"] == {"total": 5, "finished": 5, "stale": []}
    pendulum, goals = report["tasks"]["Pendulum-v1"]["own"], report["tasks"][envs[1]]["own"]
    assert set(pendulum) == {"normalisers", "sc", "oracle", "random"} and pendulum["sc"]["oracle"] is None
    assert goals["sc"]["success"] is not None and "oracle" not in goals
    assert not any(report["aggregates"][group]["sc"]["oracle"] for group in report["aggregates"])
    md = (tmp_path / "out" / "zero_shot.md").read_text()
    assert "## Pendulum-v1" in md and "Envs that are not sb3-sc's (Pendulum-v1, SCTest/GoalPoint-v0)" in md
    pendulum_section = md.split("\n## Pendulum-v1")[1].split("\n## ")[0]
    assert "### Return" in pendulum_section and "% oracle" not in pendulum_section
    assert (tmp_path / "runs" / "SCTest-GoalPoint-v0" / "sc").is_dir()


def test_job_keys_follow_the_whole_configuration():
    jobs = make_jobs([MAZE], ["sc", "sf-lap", "oracle"], [0, 1], overrides=parse_hyperparams(TINY),
                     tasks=["reach_top_left", "goal_00"])
    assert len(jobs) == 2 * 2 + 2 * 2  # the oracle: one job per task
    assert len({j.key for j in jobs}) == len(jobs)
    same = make_jobs([MAZE], ["sc"], [0], overrides=parse_hyperparams(TINY), tasks=["reach_top_left", "goal_00"])
    assert same[0].key == jobs[0].key
    changed = make_jobs([MAZE], ["sc"], [0], overrides={**parse_hyperparams(TINY), "learning_rate": 1e-3},
                        tasks=["reach_top_left", "goal_00"])
    assert changed[0].key != jobs[0].key
    assert jobs[0].config["clustering"] == "kmeans" and jobs[2].config["clustering"] is None
    assert jobs[4].config["policy_kwargs"] == {"net_arch": [16, 16]} and jobs[4].config["batch_size"] == 32
    scoped = make_jobs([MAZE], ["sc", "sf-lap", "fb"], [0], overrides={"sc.n_clusters": 7, "fb.z_dim": 5},
                       tasks=["goal_00"])
    assert scoped[0].config["n_clusters"] == 7 and scoped[1].config["n_clusters"] != 7
    assert scoped[2].config["z_dim"] == 5 and "n_clusters" not in scoped[2].config  # from zoo_configs/fbtd3.yml
    assert [j.algo for j in make_jobs(["walker"], ["goal", "sc"], [0])] == ["sc"]  # goal states: mazes only
    small = make_jobs(["Pendulum-v1"], ["sc"], [0], overrides=parse_hyperparams(["dataset:{steps: 40000, policy: "
                                                                             "random}"]))[0].config
    assert (small["n_timesteps"], small["n_clusters"]) == (5_000, 20)  # the auto preset sized for the data given
    assert len(make_jobs(["point_mass_maze", MAZE], ["sc"], [0, 0], tasks=["goal_00"])) == 1  # named twice: once
    graph, temporal = make_jobs([MAZE], ["sc-graph", "sc-temporal"], [0], tasks=["goal_00"])
    assert (graph.config["features"], graph.config["clustering"]) == ("graph", "kmeans")
    assert temporal.config["features"] == "temporal"
    assert temporal.config["features_kwargs"]["gamma"] == 0.999


def test_every_sctd3_algorithm_of_the_grid_builds_its_model(maze_dataset):
    """Each SCTD3 entry's resolved arguments construct a model (a misplaced argument fails here, not in the grid)."""
    sctd3 = ["sc", "sc-lap", "sf-minpath", "sf-lap", "sc-graph", "sc-temporal"]
    for job in make_jobs([MAZE], sctd3, [0], overrides=parse_hyperparams(TINY), tasks=["goal_00"]):
        kwargs = {k: v for k, v in job.config.items() if k not in RUN_KEYS}
        model = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, **kwargs)
        assert model.feature_learner == job.config.get("features", "minpath"), job.algo
        assert model.policy.hidden_dim == 16, job.algo  # the preset's network sizes survive the variant's own


def test_an_oracle_evaluated_on_the_way_trains_as_one_trained_straight(tmp_path, maze_dataset):
    """The oracle curve (oracle_sizing.py --curve) measures what separately trained oracle jobs would."""
    (job,) = make_jobs([MAZE], ["oracle"], [0], overrides=parse_hyperparams(TINY), tasks=["reach_top_left"],
                       episodes=1)
    straight = train_oracle(MAZE, maze_dataset, "reach_top_left", {**job.config, "n_timesteps": 40}, 0, tmp_path / "a")
    curve = oracle_model(MAZE, maze_dataset, "reach_top_left", job.config, 0, tmp_path / "b")
    fit_oracle(curve, 20)
    assert set(evaluate_job(job, curve)) == {"reach_top_left"}
    fit_oracle(curve, 20)
    for a, b in zip(straight.policy.parameters(), curve.policy.parameters(), strict=True):
        np.testing.assert_array_equal(a.detach().numpy(), b.detach().numpy())


# keys of committed grid jobs (results/zero_shot/jobs/walker/): a change here reruns the committed grid
# the grid keys of these jobs (sc: since the 0.2 option layout; results/zero_shot was renamed to them)
WALKER_KEYS = {"oracle/seed0-stand": "2f601b5721b3", "sc/seed0": "a22c2035cf56", "fb/seed0": "1bd18a2b1e9e"}


def test_the_preset_picks_the_oracle_networks_and_only_the_oracle_reads_it(tmp_path, maze_dataset):
    """``oracle_policy: URLBTD3Policy`` trains URLB's networks (saved and loaded as such); leaving it out (or
    naming SB3's MlpPolicy) is the same job as before the choice existed; an unknown name says which are
    known; the agents neither take it nor have it in their keys."""
    def job(algo, **overrides):
        tiny = parse_hyperparams(TINY) if algo != "fb" else {"batch_size": 32}  # TINY has SCTD3's keys
        return make_jobs([MAZE], [algo], [0], overrides={**tiny, **overrides}, tasks=["reach_top_left"],
                         episodes=1)[0]

    walker = {j.name.split("/", 1)[1].rsplit("-", 1)[0]: j.key  # <algo>/seed<seed>[-<task>]
              for j in make_jobs(["walker"], ["oracle", "sc", "fb"], [0])}
    assert WALKER_KEYS.items() <= walker.items()
    assert job("oracle").key == job("oracle", oracle_policy="MlpPolicy").key and "policy" not in job("oracle").config
    urlb = job("oracle", oracle_policy="URLBTD3Policy")
    model = oracle_model(MAZE, maze_dataset, "reach_top_left", urlb.config, 0, tmp_path)
    model.save(tmp_path / "model.zip")
    loaded = TD3.load(tmp_path / "model.zip", device="cpu")
    assert isinstance(loaded.policy, URLBTD3Policy) and isinstance(loaded.policy.actor.mu[1], torch.nn.LayerNorm)
    with pytest.raises(ValueError, match="oracle_policy: unknown 'CnnPolicy'; known: MlpPolicy, URLBTD3Policy"):
        job("oracle", oracle_policy="CnnPolicy")
    for algo in ("sc", "fb"):
        agent = job(algo, n_timesteps=2, oracle_policy="URLBTD3Policy")
        assert agent.key == job(algo, n_timesteps=2).key
        ALGORITHMS[algo].train(agent, maze_dataset, tmp_path / algo, "cpu")


def _start_ray(ray):
    """A local Ray instance with 2 CPUs; skips when none starts (on a loaded machine its raylet can miss
    the 30 s Ray gives it to register), after a second try."""
    for _ in range(2):
        try:
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            return
        except Exception as e:  # Ray raises a bare Exception for a node that timed out during startup
            ray.shutdown()
            error = e
    pytest.skip(f"no local Ray instance started: {error}")


def test_local_and_ray_backends_give_the_same_table(tmp_path, monkeypatch):
    ray = pytest.importorskip("ray")
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    local = run_zero_shot(algos=["sf-lap", "oracle"], backend="local", **_grid(tmp_path))
    _start_ray(ray)
    try:
        remote = run_zero_shot(algos=["sf-lap", "oracle"], backend="ray",
                               **_grid(tmp_path, out=tmp_path / "ray_out", runs=tmp_path / "ray_runs"))
    finally:
        ray.shutdown()
    assert not local["failed"] and not remote["failed"]
    assert remote["tasks"] == local["tasks"] and remote["aggregates"] == local["aggregates"]
    assert len(remote["runs"]) == 4


def test_cli_parses_the_grid():
    args = cli.build_parser().parse_args(
        ["experiment", "zero-shot", "--envs", "walker", "SC/cheetah-v0", "--algos", "sc", "oracle", "--seeds", "0", "1",
         "--jobs", "2", "--backend", "ray", "--address", "auto", "--cpus-per-job", "2", "--gpus-per-job", "0.5",
         "--hyperparams", "n_timesteps:100", "sc.n_clusters:10"])
    assert (args.command, args.experiment, args.envs, args.algos, args.seeds) == (
        "experiment", "zero-shot", ["walker", "SC/cheetah-v0"], ["sc", "oracle"], [0, 1])
    assert (args.backend, args.address, args.cpus_per_job, args.gpus_per_job, args.jobs) == ("ray", "auto", 2, 0.5, 2)
    assert str(args.out) == "results/zero_shot" and args.preset == "cpu" and args.episodes == 10
    default = cli.build_parser().parse_args(["experiment", "zero-shot", "--envs", "walker"])
    assert default.algos == ["sc", "sc-lap", "sf-minpath", "sf-lap", "fb", "goal", "oracle", "random"]
    swept = cli.build_parser().parse_args(["experiment", "zero-shot", "--envs", "walker", "--algos", "sc",
                                           "--sweep", "latent_dim:25,50"])
    assert swept.sweep == "latent_dim:25,50"  # names are checked with the grid (test_cli: one line, status 2)


def _result(algo, seed, returns, task=None):
    """A finished job's result as the runner stores it (``returns``: task -> mean episode return)."""
    job = {"algo": algo, "env_id": MAZE, "seed": seed, "task": task}
    return {"job": job, "key": f"{algo}{seed}{task}", "commit": "0" * 40, "dirty": False,
            "tasks": {t: {"return": r, "returns": [r], "success": None} for t, r in returns.items()}}


def test_report_normalises_by_the_oracle_and_the_best_zero_shot_agent():
    results = [_result("sc", s, {"goal_00": 40.0 + s, "goal_01": 1e-30}) for s in (0, 1)]
    results += [_result("sf-lap", s, {"goal_00": 20.0, "goal_01": 5.0}) for s in (0, 1)]
    oracle = {"goal_00": 81.0, "goal_01": 1e-30}
    results += [_result("oracle", s, {t: r}, task=t) for s in (0, 1) for t, r in oracle.items()]
    report = build_report(results, ["sc", "sf-lap", "oracle"], reps=100)
    goal_00, goal_01 = (report["tasks"]["point_mass_maze"][t] for t in ("goal_00", "goal_01"))
    assert goal_00["sc"]["oracle"]["value"] == pytest.approx(40.5 / 81.0)
    assert goal_00["sc"]["best"]["value"] == 1.0 and goal_00["oracle"]["best"]["value"] == 2.0  # best of sc, sf-lap
    assert goal_01["sc"]["oracle"] is None  # an oracle return below one step of reward normalises nothing
    assert goal_01["sf-lap"]["best"]["value"] == 1.0
    sc = report["aggregates"]["point_mass_maze"]["sc"]
    assert (sc["oracle"]["tasks"], sc["oracle"]["seeds"], sc["best"]["tasks"]) == (1, 2, 2)
    comparison = report["comparison"]["groups"]["point_mass_maze"]
    assert comparison["probability_of_improvement"]["value"] == 0.5  # sc wins goal_00, loses goal_01
    assert comparison["difference"]["value"] == pytest.approx((40.5 - 20.0) / 81.0)
    assert (comparison["tasks"], comparison["normalised_tasks"]) == (2, 1)  # goal_01's oracle normalises nothing


def test_one_algorithms_own_dataset_is_refused():
    with pytest.raises(ValueError, match=r"fb on SC/point_mass_maze-v0: its preset's dataset .* not `fb.dataset`"):
        make_jobs([MAZE], ["sc", "fb"], [0], overrides=parse_hyperparams(["fb.dataset:{steps: 1000, policy: ou}"]))
    jobs = make_jobs([MAZE], ["sc", "fb"], [0], overrides=parse_hyperparams(["dataset:{steps: 1000, policy: ou}"]))
    assert {j.dataset["steps"] for j in jobs} == {1000}
    with pytest.raises(ValueError, match=r"SC/point_mass_maze-v0: the dataset entry \{'steps': 1000\} lacks policy"):
        make_jobs([MAZE], ["sc"], [0], overrides=parse_hyperparams(["dataset:{steps: 1000}"]))


def test_provenance_a_dirty_tree_and_mixed_data_are_refused_and_a_rerun_reproduces(tmp_path, monkeypatch):
    """Every job names a clean commit unless told; a report never mixes datasets of a domain unless told; and
    --check-reproduce reruns finished jobs to the same returns."""
    grid = _grid(tmp_path, seeds=[0])
    monkeypatch.setattr(grid_module, "git_revision", lambda: {"commit": "abc", "dirty": True})
    with pytest.raises(ValueError, match=r"tree \(abc\) has uncommitted changes: .* or pass --allow-dirty"):
        run_zero_shot(algos=["sf-lap"], **{**grid, "allow_dirty": False})
    assert not (tmp_path / "out").exists()  # refused before anything ran
    monkeypatch.setattr(grid_module, "git_revision", lambda: {"commit": None, "dirty": None})
    with pytest.raises(ValueError, match=r"git cannot read the sb3_sc checkout .* or pass --allow-dirty"):
        run_zero_shot(algos=["sf-lap"], **{**grid, "allow_dirty": False})
    assert not (tmp_path / "out").exists()
    run_zero_shot(algos=["sf-lap", "random"], **grid)
    checked = check_reproduce([MAZE], ["sf-lap"], [0], 1, out=grid["out"], data=grid["data"],
                              overrides=grid["overrides"], tasks=grid["tasks"], episodes=1)
    assert checked["max_abs_difference"] == 0.0 and checked["jobs"][0]["dataset_matches"]
    (returns,) = checked["jobs"][0]["returns"].values()  # the maze's one task here: stored and rerun agree
    assert returns["stored"] == returns["rerun"]
    assert json.loads((tmp_path / "out" / "reproduce.json").read_text())["max_abs_difference"] == 0.0
    path = next((tmp_path / "out" / "jobs").rglob("seed0-*.json"))
    record = json.loads(path.read_text())
    path.write_text(json.dumps({**record, "dataset_digest": "0123456789ab"}))  # as if trained on other data
    with pytest.raises(ValueError, match=r"jobs of one domain trained on different data .*point_mass_maze: "
                                         r"0123456789ab \(1 jobs\)"):
        run_zero_shot(algos=["sf-lap", "random"], report_only=True, **grid)
    report = run_zero_shot(algos=["sf-lap", "random"], report_only=True, mixed_data=True, **grid)
    markdown = (tmp_path / "out" / "zero_shot.md").read_text()
    assert "**Mixed data**" in markdown and "--mixed-data" in markdown and report["settings"]["mixed_data"]
    with pytest.raises(ValueError, match=r"jobs of one domain trained on different data"):
        run_zero_shot(algos=["sf-lap", "random"], **{**grid, "seeds": [0, 1]})
    assert not list((tmp_path / "out" / "jobs").rglob("seed1-*.json"))  # refused before seed 1's jobs ran


def test_a_tree_is_dirty_for_changed_code_but_not_for_written_results(tmp_path):
    """The studies write their reports under results/: that alone must not mark the next job's commit dirty."""
    def git(*args: str) -> None:
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path, check=True,
                       capture_output=True)

    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "table.md").write_text("old\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("init", "-q")
    git("add", ".")
    git("commit", "-q", "-m", "start")
    assert git_revision(tmp_path)["dirty"] is False
    (tmp_path / "results" / "table.md").write_text("new\n")
    assert git_revision(tmp_path)["dirty"] is False
    (tmp_path / "code.py").write_text("x = 2\n")
    revision = git_revision(tmp_path)
    assert revision["dirty"] is True and len(revision["commit"]) == 40
    assert revision_label(revision) == revision["commit"][:10] + " (uncommitted changes)"
    assert revision_label({"commit": None, "dirty": False}) == "unknown"
    inside = git_revision(tmp_path / "results")
    (tmp_path / ".git").rename(tmp_path / "moved")  # no checkout: an installed release
    assert git_revision(tmp_path) == {"commit": None, "dirty": False, "version": sb3_sc.__version__}
    assert revision_label(git_revision(tmp_path)) == f"sb3_sc {sb3_sc.__version__}"
    (tmp_path / ".git").mkdir()  # a checkout that git cannot read: nobody can tell which code ran
    assert git_revision(tmp_path) == {"commit": None, "dirty": None, "version": sb3_sc.__version__}
    assert revision_label(git_revision(tmp_path)) == "unknown"
    assert inside["commit"] == revision["commit"]  # a folder inside the checkout is the checkout's


def test_file_digest_names_a_file_by_its_bytes(tmp_path):
    """Which saved model a study's result came from: the same bytes, the same digest, wherever the file lies."""
    first, second = tmp_path / "a.zip", tmp_path / "b.zip"
    first.write_bytes(b"model" * 300_000)  # more than one read block
    second.write_bytes(b"model" * 300_000)
    assert file_digest(first) == file_digest(second) == hashlib.sha256(first.read_bytes()).hexdigest()[:12]
    second.write_bytes(b"model" * 300_000 + b"!")
    assert file_digest(second) != file_digest(first)


def test_a_sweep_makes_one_variant_per_value_and_the_references_run_once(tmp_path):
    """Fig. 7's axis: ``--sweep latent_dim:4,6`` gives ``sc@latent_dim=4`` and ``sc@latent_dim=6``, each its own
    jobs (its value in the config and the key), rebuilt from its name alone; the report has a row for each."""
    algos = sweep(["sc", "random"], "latent_dim:4,6")
    assert algos == ["sc@latent_dim=4", "sc@latent_dim=6", "random"]
    jobs = make_jobs([MAZE], algos, [0], overrides=parse_hyperparams(TINY), tasks=["reach_top_left"], episodes=1)
    assert [j.config.get("latent_dim") for j in jobs] == [4, 6, None] and len({j.key for j in jobs}) == 3
    scoped = make_jobs([MAZE], algos[:1], [0], overrides={**parse_hyperparams(TINY), "sc.n_clusters": 5},
                       tasks=["reach_top_left"], episodes=1)
    assert scoped[0].config["n_clusters"] == 5  # the algorithm's own overrides reach its variants
    one = make_jobs([MAZE], algos[:2], [0], overrides={**parse_hyperparams(TINY), "sc@latent_dim=4.n_clusters": 5},
                    tasks=["reach_top_left"], episodes=1)
    assert [j.config["n_clusters"] for j in one] == [5, jobs[1].config["n_clusters"]]  # one variant's own override
    with pytest.raises(ValueError, match="unknown algorithm 'scx'"):
        sweep(["scx"], "latent_dim:4,6")
    report = run_zero_shot(algos=algos, **_grid(tmp_path, seeds=[0]))
    assert set(algos) <= set(report["tasks"]["point_mass_maze"]["reach_top_left"])
    assert "--algos sc@latent_dim=4 sc@latent_dim=6 random" in (tmp_path / "out" / "zero_shot.md").read_text()
    with pytest.raises(ValueError, match="expected <algo>@<key>=<value>"):
        make_jobs([MAZE], ["sc@latent_dim"], [0])
