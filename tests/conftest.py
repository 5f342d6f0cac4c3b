import gymnasium as gym
import numpy as np
import pytest

import sb3_sc  # noqa: F401  (registers the SC/* ids)
from sb3_sc import OfflineDataset


@pytest.fixture(scope="session")
def maze_dataset() -> OfflineDataset:
    """2.5k maze transitions: two full episodes and a cut-short third."""
    env = gym.make("SC/point_mass_maze-v0")
    data = OfflineDataset.collect(env, 2_500, policy="ou", seed=0, progress_bar=False)
    env.close()
    return data


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)
