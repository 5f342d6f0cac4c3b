"""Gymnasium wrappers for task-conditioned agents."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


class TaskConditionedObservation(gym.ObservationWrapper):
    """Observation becomes ``[obs, w]``; w is fixed by :meth:`set_task` or resampled on the
    sqrt(d) sphere at each reset. With it, SB3's ``evaluate_policy(model, env)`` works for a
    task-conditioned model, and any SB3 algorithm can learn task-conditioned.

    :param task_dim: d
    :param task: a fixed task (d,), or None to resample at each reset
    """

    def __init__(self, env: gym.Env, task_dim: int, task: np.ndarray | None = None) -> None:
        super().__init__(env)
        box = env.observation_space
        if not isinstance(box, gym.spaces.Box) or len(box.shape) != 1:
            raise ValueError(f"TaskConditionedObservation needs a flat Box observation space, got {box}")
        self.task_dim = task_dim
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (box.shape[0] + task_dim,), np.float32)
        self.fixed_task: np.ndarray | None = None
        self.task = np.zeros(task_dim, np.float32)
        if task is not None:
            self.set_task(task)

    def set_task(self, task: np.ndarray | None) -> None:
        """Fix the task (None: resample at every reset)."""
        if task is not None:
            task = np.asarray(task, np.float32)
            if task.shape != (self.task_dim,):
                raise ValueError(f"task must have shape ({self.task_dim},), got {task.shape}")
            self.task = task
        self.fixed_task = task

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(**kwargs)
        if self.fixed_task is None:
            g = self.np_random.standard_normal(self.task_dim)
            self.task = (np.sqrt(self.task_dim) * g / np.linalg.norm(g)).astype(np.float32)
        return self.observation(obs), info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(observation, np.float32), self.task])


class ClusterRewardWrapper(gym.Wrapper):
    """Adds ``info["cluster"]`` and ``info["reward_approx"]`` = phi(s') . w for a trained SCTD3.

    :param model: a trained :class:`~sb3_sc.sctd3.SCTD3` (``cluster`` needs a clustered model)
    :param task: with a task, the reward becomes phi(s') . w (the cluster-approximated reward);
        without, the env's reward is kept and ``reward_approx`` uses ``model.task`` if set
    """

    def __init__(self, env: gym.Env, model: Any, task: np.ndarray | None = None) -> None:
        super().__init__(env)
        self.model = model
        self.task = None if task is None else np.asarray(task, np.float32)
        if self.task is not None and self.task.shape != (model.task_dim,):
            raise ValueError(f"task must have shape ({model.task_dim},), got {self.task.shape}")

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.model.policy.clusterer is not None:
            info["cluster"] = int(self.model.cluster(obs)[0])
        w = self.task if self.task is not None else self.model.task
        if w is not None:
            info["reward_approx"] = float(self.model.features(obs)[0] @ w)
            if self.task is not None:
                reward = info["reward_approx"]
        return obs, reward, terminated, truncated, info
