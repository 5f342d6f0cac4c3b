"""zoo_configs presets: one rl_zoo3 file per algorithm and preset, read by load_preset."""

import argparse
import inspect
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

import sc_envs
from sb3_sc import FBTD3, SCTD3, GoalTD3, OfflineDataset, pipeline
from sb3_sc.common.conditioned import ConditionedTD3
from sb3_sc.zoo import (
    RUN_KEYS,
    auto_preset,
    goal_td3_kwargs,
    load_preset,
    parse_hyperparams,
    preset_file,
    presets,
    with_overrides,
)

MAZE = "SC/point_mass_maze-v0"
MAZES = [spec.env_id for name, spec in sc_envs.DOMAINS.items() if sc_envs.geometry(name) is not None]
# what load_preset returned when the presets were one env -> preset -> arguments file per algorithm
PINNED = {
    ("sctd3", MAZE, "cpu"): {
        "n_timesteps": 30000, "dataset": {"steps": 200000, "policy": "ou"}, "n_clusters": 100, "latent_dim": 50,
        "batch_size": 256, "learning_rate": 3e-4, "gamma": 0.99, "tau": 0.01, "mix_ratio": 0.5,
        "goal_reacher_kwargs": {"goal_mix": [0.2, 0.5, 0.3]}, "clustering_kwargs": {"alpha": 0.1},
        "target_policy_noise": 0.2, "target_noise_clip": 0.3,
        "policy_kwargs": {"hidden_dim": 256, "branch_dim": 128, "encoder_hidden_dim": 256}},
    ("sctd3", "SC/quadruped-v0", "paper"): {
        "n_timesteps": 1000000, "dataset": {"steps": 5000000, "policy": "random"}, "n_clusters": 50,
        "latent_dim": 50, "batch_size": 1024, "learning_rate": 1e-4, "gamma": 0.98, "tau": 0.01, "mix_ratio": 0.5,
        "goal_reacher_kwargs": {"goal_mix": [0.5, 0.0, 0.5]}, "clustering_kwargs": {"alpha": 0.1},
        "target_policy_noise": 0.2, "target_noise_clip": 0.3,
        "policy_kwargs": {"hidden_dim": 1024, "branch_dim": 512, "encoder_hidden_dim": 512}},
    ("sctd3", "SC/pointmaze-u-v0", "cpu"): {
        "n_timesteps": 20000, "dataset": {"steps": 200000, "policy": "ou"}, "n_clusters": 50, "latent_dim": 50,
        "batch_size": 256, "learning_rate": 3e-4, "gamma": 0.99, "tau": 0.01, "mix_ratio": 0.5,
        "goal_reacher_kwargs": {"goal_mix": [0.2, 0.5, 0.3]}, "clustering_kwargs": {"alpha": 0.1},
        "target_policy_noise": 0.2, "target_noise_clip": 0.3,
        "policy_kwargs": {"hidden_dim": 256, "branch_dim": 128, "encoder_hidden_dim": 256}},
    ("fbtd3", "SC/walker-v0", "paper"): {
        "n_timesteps": 1000000, "dataset": {"steps": 5000000, "policy": "random"}, "z_dim": 50, "batch_size": 1024,
        "learning_rate": 1e-4, "gamma": 0.98, "tau": 0.01, "mix_ratio": 0.5, "ortho_coef": 1.0,
        "target_policy_noise": 0.2, "target_noise_clip": 0.3,
        "policy_kwargs": {"hidden_dim": 1024, "branch_dim": 512, "backward_hidden_dim": 512, "backward_lr_coef": 1.0}},
}


@pytest.mark.parametrize("key", list(PINNED), ids="-".join)
def test_load_preset_returns_the_pinned_arguments(key):
    algo, env_id, preset = key
    assert load_preset(env_id, preset, algo=algo) == PINNED[key]


@pytest.mark.parametrize("algo", ["sctd3", "fbtd3", "goaltd3"])
def test_one_rl_zoo_file_per_preset(algo):
    assert presets(algo) == ["cpu", "paper"]
    assert preset_file(algo).name == f"{algo}.yml" and preset_file(algo, "paper").name == f"{algo}_paper.yml"
    for preset in presets(algo):
        config = yaml.safe_load(preset_file(algo, preset).read_text())
        for env_id, hyperparams in config.items():  # what rl_zoo3's -conf reads: env id -> constructor arguments
            assert hyperparams["policy"] == "MlpPolicy" and hyperparams["n_timesteps"] > 0
            assert load_preset(env_id, preset, algo=algo) == {k: v for k, v in hyperparams.items() if k != "policy"}


@pytest.mark.parametrize("preset", ["cpu", "paper"])
@pytest.mark.parametrize("env_id", MAZES)
def test_goaltd3_files_hold_the_sctd3_goal_reacher(env_id, preset):
    sc = load_preset(env_id, preset)
    expected = {"n_timesteps": sc["n_timesteps"], "dataset": sc["dataset"], **goal_td3_kwargs(sc)}
    goal = load_preset(env_id, preset, algo="goaltd3")
    assert {**goal, "goal_mix": tuple(goal.get("goal_mix", ()))} == {**expected,
                                                                    "goal_mix": expected.get("goal_mix", ())}


@pytest.mark.parametrize("env_id", [spec.env_id for spec in sc_envs.DOMAINS.values()])
def test_every_env_has_cpu_and_paper_presets(env_id):
    cpu, paper = load_preset(env_id, "cpu"), load_preset(env_id, "paper")
    assert paper["batch_size"] == 1024 and paper["learning_rate"] == 1e-4
    assert paper["policy_kwargs"]["hidden_dim"] == 1024
    assert paper["n_timesteps"] == 1_000_000 and paper["mix_ratio"] == 0.5
    assert paper["clustering_kwargs"] == {"alpha": 0.1}
    assert paper["gamma"] == (0.99 if "maze" in env_id else 0.98)
    assert cpu["policy_kwargs"]["hidden_dim"] <= 256


def test_maze_paper_preset_matches_table_1():
    paper = load_preset("SC/point_mass_maze-v0", "paper")
    assert paper["n_clusters"] == 100 and paper["latent_dim"] == 50 and paper["dataset"]["steps"] == 10_000_000


def test_unknown_preset_raises():
    with pytest.raises(KeyError, match="no preset 'gpu'; known: cpu, paper"):
        load_preset("SC/walker-v0", "gpu")
    with pytest.raises(KeyError, match="no entry for 'SC/hopper-v0'"):
        load_preset("SC/hopper-v0")
    with pytest.raises(FileNotFoundError, match=r"ppo\.yml: no such hyperparameter file"):
        load_preset("SC/walker-v0", algo="ppo")


def test_hyperparams_parse_as_yaml():
    parsed = parse_hyperparams(["batch_size:512", "learning_rate: 1e-4", "tau:1.0e-2",
                                "goal_reacher_kwargs:{n_step: 5}", "clustering:null", "features:laplacian"])
    assert parsed == {"batch_size": 512, "learning_rate": 1e-4, "tau": 0.01, "goal_reacher_kwargs": {"n_step": 5},
                      "clustering": None, "features": "laplacian"}
    with pytest.raises(ValueError, match="expected key:value"):
        parse_hyperparams(["goal_n_step=5"])


def test_swapping_a_component_drops_the_arguments_of_the_one_it_replaces():
    preset = {"clustering": "kmeans", "clustering_kwargs": {"alpha": 0.1}, "features": "minpath"}
    assert with_overrides(preset, {"clustering": None}) == {"clustering": None, "features": "minpath"}
    assert with_overrides(preset, {"clustering": "kcenters", "clustering_kwargs": {"refit_every": 5}})[
        "clustering_kwargs"] == {"refit_every": 5}
    assert with_overrides(preset, {"clustering": "kmeans"})["clustering_kwargs"] == {"alpha": 0.1}  # not a swap
    sf = with_overrides(auto_preset(gym.make(MAZE)), {"clustering": None})  # SF from the auto preset of k-means
    data = OfflineDataset.collect(gym.make(MAZE), 300, seed=0, progress_bar=False)
    assert SCTD3("MlpPolicy", MAZE, dataset=data, **{k: v for k, v in sf.items() if k not in RUN_KEYS}).task_dim == 50


def test_goal_td3_matches_the_presets_goal_reacher():
    preset = with_overrides(load_preset(MAZE, "cpu"), {"goal_reacher_kwargs": {"n_step": 3, "gamma": 0.995}})
    data = OfflineDataset.collect(gym.make(MAZE), 300, policy="ou", seed=0, progress_bar=False)  # future-state goals
    goal = GoalTD3("MlpPolicy", MAZE, dataset=data, **goal_td3_kwargs(preset))
    assert goal.goal_mix == (0.2, 0.5, 0.3) and goal.learning_rate == preset["learning_rate"]
    sc = SCTD3("MlpPolicy", MAZE, dataset=data, **{k: v for k, v in preset.items() if k not in RUN_KEYS})
    for name in ("goal_mix", "n_step", "gamma", "max_steps"):
        assert getattr(goal.policy.goal_reacher, name) == getattr(sc.policy.goal_reacher, name), name
    assert sc.policy.goal_reacher.n_step == 3 and sc.policy.goal_reacher.gamma == 0.995


# --- rl_zoo3: python -m sb3_sc.zoo train|enjoy, -optimize -------------------------------------

TINY_NETS = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
TINY = [f"policy_kwargs:{TINY_NETS!r}", "n_clusters:8", "latent_dim:8", "batch_size:32"]  # rl_zoo3 evaluates values
ONE_TASK = ["--eval-episodes", "1", "--eval-env-kwargs", "task:'goal_07'"]  # one 1000-step episode per evaluation


def zoo(cwd, *args):
    """``python -m sb3_sc.zoo ARGS`` in ``cwd``, one thread; its output (stdout and stderr)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, "-m", "sb3_sc.zoo", *args], cwd=cwd, env=env, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return run.stdout + run.stderr


@pytest.mark.parametrize(("algo", "preset"), [("sctd3", "cpu"), ("sctd3", "paper"), ("fbtd3", "cpu"),
                                              ("goaltd3", "paper")])
def test_rl_zoo_reads_the_preset_files_as_load_preset_does(algo, preset, tmp_path):
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.exp_manager import ExperimentManager

    manager = ExperimentManager(argparse.Namespace(), algo, MAZE, str(tmp_path), config=str(preset_file(algo, preset)))
    hyperparams, _ = manager.read_hyperparameters()
    assert hyperparams.pop("policy") == "MlpPolicy"
    assert hyperparams == load_preset(MAZE, preset, algo=algo)


def test_register_adds_our_algorithms_wherever_rl_zoo3_looks_them_up():
    pytest.importorskip("rl_zoo3")
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.train

    from sb3_sc.zoo.launcher import OfflineExperimentManager, register

    register()
    for name in ("rl_zoo3", "rl_zoo3.utils", "rl_zoo3.train", "rl_zoo3.enjoy", "rl_zoo3.exp_manager"):
        algos = sys.modules[name].ALGOS
        assert (algos["sctd3"], algos["fbtd3"], algos["goaltd3"], algos["td3"].__name__) == (SCTD3, FBTD3, GoalTD3,
                                                                                            "TD3")
    assert "sctd3" in rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER
    assert rl_zoo3.train.ExperimentManager is OfflineExperimentManager


def test_offline_manager_defaults_to_our_presets_and_refuses_algos_without_a_sampler(tmp_path):
    pytest.importorskip("rl_zoo3")
    from sb3_sc.zoo.launcher import OfflineExperimentManager

    manager = OfflineExperimentManager(argparse.Namespace(), "fbtd3", MAZE, str(tmp_path),
                                       optimize_hyperparameters=True)
    assert manager.config == str(preset_file("fbtd3"))
    with pytest.raises(ValueError, match="no sampler for fbtd3; samplers: sctd3"):
        manager.hyperparameters_optimization()


def test_offline_manager_leaves_the_oracles_preset_keys_out_of_the_agents_arguments(tmp_path):
    pytest.importorskip("rl_zoo3")
    from sb3_sc.zoo.launcher import OfflineExperimentManager

    manager = OfflineExperimentManager(argparse.Namespace(), "sctd3", "SC/quadruped-v0", str(tmp_path))
    hyperparams, *_ = manager._preprocess_hyperparams({"n_timesteps": 10, "batch_size": 32, "policy": "MlpPolicy",
                                                       "oracle_policy": "URLBTD3Policy"})
    assert hyperparams == {"batch_size": 32, "policy": "MlpPolicy"}


def test_sctd3_sampler_gives_sctd3_arguments():
    optuna = pytest.importorskip("optuna")
    from sb3_sc.zoo.hyperparams_opt import convert_sctd3_params, sample_sctd3_params

    params = {"learning_rate": 1e-4, "batch_size": 512, "n_clusters": 25, "latent_dim": 25, "mix_ratio": 0.3,
              "kmeans_alpha": 0.05, "tau": 0.005, "net": "medium"}
    sampled = sample_sctd3_params(optuna.trial.FixedTrial(params), 2, 1, {})
    assert sampled == convert_sctd3_params(params)
    assert sampled["policy_kwargs"] == {"hidden_dim": 512, "branch_dim": 256, "encoder_hidden_dim": 512}
    arguments = {*inspect.signature(SCTD3.__init__).parameters, *inspect.signature(ConditionedTD3.__init__).parameters}
    assert set(sampled) <= arguments


def test_enjoy_needs_a_quoted_task():
    pytest.importorskip("rl_zoo3")
    from sb3_sc.zoo.launcher import enjoy_task, main

    assert enjoy_task(["--algo", "sctd3", "--env-kwargs", "task:'goal_07'", "-n", "5"]) == "goal_07"
    assert enjoy_task(["--algo", "ppo"]) is None
    with pytest.raises(ValueError, match="quote the name"):
        enjoy_task(["--algo", "sctd3", "--env-kwargs", "task:goal_07"])
    with pytest.raises(ValueError, match="on one task"):
        enjoy_task(["--algo", "fbtd3"])
    assert main(["fly"]) == 2


def test_rl_zoo_train_then_enjoy_zero_shot(tmp_path):
    """The zoo's train: the dataset spec collected on first use, zero-shot evaluations, the zoo's logs/ layout;
    its enjoy: the trained agent on a task of --env-kwargs."""
    pytest.importorskip("rl_zoo3")
    out = zoo(tmp_path, "train", "--algo", "sctd3", "--env", MAZE, "-conf", str(preset_file("sctd3")), "-n", "20",
              "--seed", "0", "--eval-freq", "10", *ONE_TASK, "-params", "dataset:dict(steps=1500, policy='ou')", *TINY)
    run = tmp_path / "logs" / "sctd3" / "SC-point_mass_maze-v0_1"
    assert "Eval num_timesteps=20, mean zero-shot return over 1 task" in out and "zero_shot_return" in out
    for name in ("SC-point_mass_maze-v0.zip", "best_model.zip", "evaluations.npz", "SC-point_mass_maze-v0/config.yml"):
        assert (run / name).is_file(), name
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [10, 20] and evaluations["results"].shape == (2, 1)
    config = yaml.load((run / "SC-point_mass_maze-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert config["dataset"] == {"steps": 1500, "policy": "ou"} and config["n_clusters"] == 8
    assert len(list((tmp_path / "data" / "zero_shot").glob("point_mass_maze_ou_1500-*/buffer/*.npz"))) == 2
    data = OfflineDataset.load(next((tmp_path / "data" / "zero_shot").glob("point_mass_maze_ou_1500-*")))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the zoo's subprocess (OMP_NUM_THREADS=1): float sums depend on the thread count
    try:
        direct = pipeline.train(MAZE, data, tmp_path / "direct", steps=20, seed=0, n_clusters=8, latent_dim=8,
                                  batch_size=32, policy_kwargs=TINY_NETS)
    finally:
        torch.set_num_threads(threads)
    trained = SCTD3.load(run / "SC-point_mass_maze-v0.zip").policy.state_dict()
    assert all(torch.equal(value, trained[key]) for key, value in direct.policy.state_dict().items())  # sb3-sc train's

    out = zoo(tmp_path, "enjoy", "--algo", "sctd3", "--env", MAZE, "-f", "logs", "--no-render", "-n", "1000",
              "--env-kwargs", "task:'goal_07'")
    assert "Zero-shot on task 'goal_07', inferred from 1500 transitions" in out
    assert "1 Episodes" in out and "Mean reward:" in out


def test_rl_zoo_optimize_sctd3_with_shared_storage(tmp_path):
    """-optimize: two trials of SCTD3's own sampler, the mean zero-shot return as objective, in an sqlite study
    that other machines could join (--storage, --study-name)."""
    optuna = pytest.importorskip("optuna")
    OfflineDataset.collect(gym.make(MAZE), 1000, policy="ou", seed=0, progress_bar=False).save(tmp_path / "maze")
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    zoo(tmp_path, "train", "--algo", "sctd3", "--env", MAZE, "-optimize", "--storage", storage, "--study-name", "sc",
        "--n-trials", "2", "--sampler", "random", "--pruner", "none", "--no-optim-plots", "-n", "4",
        "--n-evaluations", "1", "--seed", "0", *ONE_TASK, "-params", f"dataset:'{tmp_path / 'maze'}'", "n_clusters:8")
    trials = optuna.load_study(study_name="sc", storage=storage).trials
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE"]
    assert all(np.isfinite(t.value) and {"n_clusters", "net", "learning_rate"} <= set(t.params) for t in trials)


def test_rl_zoo_trains_sctd3_on_an_env_no_preset_names(tmp_path, monkeypatch, capsys):
    """A gymnasium-robotics goal env: registered without --gym-packages, sized by auto_preset, its Dict
    observation flattened by GoalObservation, evaluated on its own goals."""
    pytest.importorskip("rl_zoo3")
    from sb3_sc.zoo.launcher import main

    monkeypatch.chdir(tmp_path)
    assert main(["train", "--algo", "sctd3", "--env", "PointMaze_UMaze-v3", "-n", "10", "--seed", "0",
                 "--eval-freq", "5", "--eval-episodes", "1", "-params", "dataset:dict(steps=600, policy='random')",
                 *TINY]) == 0
    out = capsys.readouterr().out
    assert "PointMaze_UMaze-v3 has no entry in" in out and "mean zero-shot return on the env's own reward" in out
    chosen = yaml.safe_load((tmp_path / "logs" / "auto_presets" / "PointMaze_UMaze-v3.yml").read_text())
    assert chosen["PointMaze_UMaze-v3"]["env_wrapper"] == "sb3_sc.common.envs.GoalObservation"
    assert chosen["PointMaze_UMaze-v3"]["gamma"] == pytest.approx(1 - 1 / 30)  # 300-step episodes
    run = tmp_path / "logs" / "sctd3" / "PointMaze_UMaze-v3_1"
    assert np.load(run / "evaluations.npz")["timesteps"].tolist() == [5, 10]
    assert main(["train", "--algo", "sctd3", "--env", "PointMaze_UMaze-v9"]) == 2
    assert "unknown env id 'PointMaze_UMaze-v9'" in capsys.readouterr().err


def test_rl_zoo_imports_its_gym_packages_before_it_looks_up_the_env(tmp_path, monkeypatch, capsys):
    """rl_zoo3's --gym-packages register ids: the launcher imports them before it checks --env."""
    from sb3_sc.zoo import launcher
    from sb3_sc.zoo.launcher import main
    (tmp_path / "my_zoo_envs.py").write_text(
        "import gymnasium as gym\n"
        "gym.register('MyZooPendulum-v0', entry_point='gymnasium.envs.classic_control:PendulumEnv', "
        "max_episode_steps=200)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(launcher, "COMMANDS", {"train": lambda: None})  # the lookup only, not rl_zoo3's run
    assert main(["train", "--algo", "sctd3", "--env", "MyZooPendulum-v0", "--gym-packages", "my_zoo_envs"]) == 0
    assert main(["train", "--algo", "sctd3", "--env", "MyOtherEnv-v0"]) == 2
    assert "(pass --gym-packages MODULE for the package that does)" in capsys.readouterr().err


def test_rl_zoo_enjoys_an_env_no_preset_names_on_its_recorded_reward(tmp_path, monkeypatch, capsys):
    """MountainCarContinuous: trained at the auto preset, enjoyed with no task (the reward its data recorded);
    a goal env is refused in one line (its goal changes every episode)."""
    pytest.importorskip("rl_zoo3")
    from sb3_sc.zoo.launcher import RECORDED_REWARD, enjoy_task, main

    monkeypatch.chdir(tmp_path)
    env_id = "MountainCarContinuous-v0"
    assert main(["train", "--algo", "sctd3", "--env", env_id, "-n", "5", "--seed", "0", "--eval-freq", "-1",
                 "-params", "dataset:dict(steps=600, policy='random')", *TINY]) == 0
    assert enjoy_task(["--algo", "sctd3", "--env", env_id]) == RECORDED_REWARD
    capsys.readouterr()
    assert main(["enjoy", "--algo", "sctd3", "--env", env_id, "-f", "logs", "--no-render", "-n", "300"]) == 0
    out = capsys.readouterr().out
    assert "Zero-shot on the reward its dataset recorded, inferred from 600 transitions" in out
    assert main(["enjoy", "--algo", "sctd3", "--env", "PointMaze_UMaze-v3", "-f", "logs", "--no-render"]) == 2
    assert "draws a new goal every episode" in capsys.readouterr().err


@pytest.mark.parametrize("algo", ["fbtd3", "goaltd3"])
def test_rl_zoo_trains_and_enjoys_fbtd3_and_goaltd3(algo, tmp_path, monkeypatch, capsys):
    """In this process (the subprocess tests above cover the command line): their default presets
    (no -conf), a dataset folder, enjoy on a task."""
    pytest.importorskip("rl_zoo3")
    from sb3_sc.zoo.launcher import ALGOS, main

    monkeypatch.chdir(tmp_path)
    OfflineDataset.collect(gym.make(MAZE), 1000, policy="ou", seed=0, progress_bar=False).save(tmp_path / "maze")
    assert main(["train", "--algo", algo, "--env", MAZE, "-n", "5", "--seed", "0", "--eval-freq", "-1",
                 "-params", f"dataset:'{tmp_path / 'maze'}'", "batch_size:32"]) == 0
    model = ALGOS[algo].load(tmp_path / "logs" / algo / "SC-point_mass_maze-v0_1" / "SC-point_mass_maze-v0.zip")
    assert model.num_timesteps == 5 and model.dataset_path == str(tmp_path / "maze")
    assert main(["enjoy", "--algo", algo, "--env", MAZE, "-f", "logs", "--no-render", "--env-kwargs",
                 "task:'goal_19'"]) == 0
    assert "Zero-shot on task 'goal_19', inferred from 1000 transitions" in capsys.readouterr().out


@pytest.mark.parametrize(("env_id", "gamma"), [("Reacher-v5", 0.95), ("PointMaze_Medium-v3", 1 - 1 / 60),
                                               ("HalfCheetah-v5", 0.99)])
def test_auto_preset_derives_its_sizes_from_the_episode_and_the_data(env_id, gamma):
    from sb3_sc import make_env
    from sb3_sc.zoo import auto_preset, load_preset

    env = make_env(env_id)
    small, large = auto_preset(env, 1_000), auto_preset(env, 2_000_000)
    assert small["gamma"] == large["gamma"] == pytest.approx(gamma, abs=1e-6)  # 1 - 1/clip(T/10, 20, 100)
    assert (small["n_clusters"], small["n_timesteps"]) == (10, 5_000)  # the floors
    assert (large["n_clusters"], large["n_timesteps"]) == (100, 50_000)  # the caps
    assert auto_preset(env)["n_clusters"] == 100 and auto_preset(env)["n_timesteps"] == 25_000  # 200k transitions
    maze = load_preset("SC/point_mass_maze-v0")
    assert {k: small[k] for k in ("latent_dim", "batch_size", "learning_rate", "policy_kwargs")} == \
        {k: maze[k] for k in ("latent_dim", "batch_size", "learning_rate", "policy_kwargs")}
