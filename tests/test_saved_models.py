"""Models saved by sb3_sc 0.1 (tests/data/models_0.1, written by that release: every kind of agent, tiny) load
in this one with their options moved, act as they did, and train on."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from sb3_sc import FBTD3, SCTD3, GoalTD3, OfflineDataset

SAVED = Path(__file__).parent / "data" / "models_0.1"
KINDS = {"sc": SCTD3, "sc_temporal": SCTD3, "sc_kcenters": SCTD3, "fb": FBTD3, "goal": GoalTD3}


@pytest.mark.parametrize("name", list(KINDS))
def test_a_model_saved_by_0_1_loads_acts_the_same_and_trains(name):
    data = OfflineDataset.load(SAVED / "data")
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)  # it loads as it trained: nothing to warn the user about
        model = KINDS[name].load(SAVED / name, env=gym.make("SC/point_mass_maze-v0"), dataset=data)
    condition = data.observations[100] if name == "goal" else np.ones(model.condition_dim, np.float32)
    expected = json.loads((SAVED / "actions.json").read_text())["actions"][name]
    np.testing.assert_array_equal(model.predict(data.observations[:7], task=condition, deterministic=True)[0],
                                  np.asarray(expected, np.float32))
    model.learn(3, reset_num_timesteps=False)
    if name == "sc":
        assert model.goal_reacher_kwargs["goal_mix"] == [0.2, 0.5, 0.3] and model.clustering_kwargs["alpha"] == 0.2
    if name == "sc_temporal":  # with_goal_reacher=True and policy_kwargs["temporal_kwargs"] in 0.1
        assert model.policy.goal_reacher is not None and model.features_kwargs == {"tau": 0.05}
        assert "temporal_kwargs" not in model.policy_kwargs
    if name == "sc_kcenters":
        assert model.clustering_kwargs == {"refit_every": 1000, "n_points": 300}
