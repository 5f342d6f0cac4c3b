"""zoo_configs presets."""

import pytest

import sc_envs
from sb3_sc.zoo import goal_td3_kwargs, load_preset, parse_hyperparams


@pytest.mark.parametrize("env_id", [spec.env_id for spec in sc_envs.DOMAINS.values()])
def test_every_env_has_cpu_and_paper_presets(env_id):
    cpu, paper = load_preset(env_id, "cpu"), load_preset(env_id, "paper")
    assert paper["batch_size"] == 1024 and paper["learning_rate"] == 1e-4
    assert paper["policy_kwargs"]["hidden_dim"] == 1024
    assert paper["n_timesteps"] == 1_000_000 and paper["mix_ratio"] == 0.5 and paper["kmeans_alpha"] == 0.1
    assert paper["gamma"] == (0.99 if "maze" in env_id else 0.98)
    assert cpu["policy_kwargs"]["hidden_dim"] <= 256


def test_maze_paper_preset_matches_table_1():
    paper = load_preset("SC/point_mass_maze-v0", "paper")
    assert paper["n_clusters"] == 100 and paper["latent_dim"] == 50 and paper["dataset"]["steps"] == 10_000_000


def test_unknown_preset_raises():
    with pytest.raises(KeyError, match="no preset 'gpu'"):
        load_preset("SC/walker-v0", "gpu")
    with pytest.raises(KeyError, match="no entry for 'SC/hopper-v0'"):
        load_preset("SC/hopper-v0")


def test_hyperparams_parse_as_yaml():
    parsed = parse_hyperparams(["goal_n_step:5", "learning_rate: 1e-4", "tau:1.0e-2", "phase_steps:[25000, 5000, 1000]",
                                "clustering:null", "features:laplacian"])
    assert parsed == {"goal_n_step": 5, "learning_rate": 1e-4, "tau": 0.01, "phase_steps": [25000, 5000, 1000],
                      "clustering": None, "features": "laplacian"}
    with pytest.raises(ValueError, match="expected key:value"):
        parse_hyperparams(["goal_n_step=5"])


def test_goal_td3_matches_the_presets_goal_reacher():
    from sb3_sc import GoalTD3

    preset = load_preset("SC/point_mass_maze-v0", "cpu")
    goal = GoalTD3("MlpPolicy", "SC/point_mass_maze-v0", **goal_td3_kwargs(preset))
    assert goal.goal_mix == tuple(preset["goal_mix"]) and goal.learning_rate == preset["learning_rate"]
