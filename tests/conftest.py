import gymnasium as gym
import numpy as np
import pytest

import sb3_sc  # noqa: F401  (registers the SC/* ids)
from sb3_sc import OfflineDataset


class GoalPointEnv(gym.Env):
    """A goal env with a Dict observation (as gymnasium-robotics' PointMaze): the point moves by its action,
    a new goal at every reset, reward 1 and ``info["success"]`` within 0.15 of it, 20 steps per episode."""

    observation_space = gym.spaces.Dict({
        "observation": gym.spaces.Box(-np.inf, np.inf, (4,), np.float64),
        "achieved_goal": gym.spaces.Box(-np.inf, np.inf, (2,), np.float64),
        "desired_goal": gym.spaces.Box(-np.inf, np.inf, (2,), np.float64),
    })
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def _obs(self) -> dict[str, np.ndarray]:
        return {"observation": np.concatenate([self.xy, self.xy]) * 0.1, "achieved_goal": self.xy.copy(),
                "desired_goal": self.goal.copy()}

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        self.xy, self.goal = self.np_random.uniform(-0.3, 0.3, (2, 2))
        self.t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        self.xy = self.xy + 0.05 * np.asarray(action, np.float64)
        self.t += 1
        obs = self._obs()
        reward = float(self.compute_reward(obs["achieved_goal"], self.goal, {}))
        return obs, reward, False, self.t >= 20, {"success": reward > 0}

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: object) -> np.ndarray:
        return (np.linalg.norm(achieved_goal - desired_goal, axis=-1) <= 0.15).astype(np.float64)


gym.register("SCTest/GoalPoint-v0", entry_point=GoalPointEnv)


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
