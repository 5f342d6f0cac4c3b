"""GoalTD3: the goal reacher on its own, the goal-conditioned reference agent."""

from __future__ import annotations

from typing import Any, ClassVar, cast

import numpy as np
import torch
from stable_baselines3.common.type_aliases import GymEnv

from sb3_sc.common.conditioned import ConditionedTD3
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.options import Change, Removed, upgrade
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.goal.policies import GoalTD3Policy
from sb3_sc.goal.reacher import check_goal_mix, default_goal_mix

GOAL_CHANGES: dict[str, Change] = {
    "max_steps": Removed(1000, "a study lever, measured to give nothing; benchmarks/studies/levers.py keeps it"),
}
"""GoalTD3's options that went (see :mod:`sb3_sc.common.options`)."""


class GoalTD3(ConditionedTD3):
    """Goal-conditioned TD3 with hindsight goals, reward -1 per step, done when s' == g (Section 4.2).

    Given a reward instead of a goal, :meth:`infer_task` takes the best-rewarded sample state as
    the goal (as HILP's goal-conditioned baseline does).

    :param goal_mix: hindsight mix (s', geometric future state, random batch state); None: (0.2, 0.5, 0.3)
        offline, which learns longer distances than the paper's (0.5, 0, 0.5), and the paper's online
    :param n_step: steps of the TD targets (1: one-step; see :class:`~sb3_sc.goal.GoalReacher`)

    The other options are :class:`~sb3_sc.common.conditioned.ConditionedTD3`'s (SB3's TD3's).
    """

    condition_name: ClassVar[str] = "goal"
    policy_aliases: ClassVar[dict[str, type]] = {"MlpPolicy": GoalTD3Policy}
    policy: GoalTD3Policy

    def __init__(self, policy: str | type[GoalTD3Policy], env: GymEnv | str | None,
                 dataset: OfflineDataset | None = None, goal_mix: tuple[float, float, float] | None = None,
                 n_step: int = 1, **kwargs: Any) -> None:
        if goal_mix is not None:
            check_goal_mix(goal_mix)
        if n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {n_step}")
        init = kwargs.pop("_init_setup_model", True)
        own = {name: kwargs.pop(name) for name in list(kwargs) if name in GOAL_CHANGES}
        upgrade(type(self).__name__, own, GOAL_CHANGES, {})
        super().__init__(policy, env, dataset=dataset, _init_setup_model=False, **kwargs)
        self.goal_mix = tuple(goal_mix or default_goal_mix(dataset is not None))
        self.n_step = n_step
        self._goal: np.ndarray | None = None
        if init:
            self._setup_model()

    def _condition_dim(self) -> int:
        return self.obs_dim

    def _policy_kwargs(self) -> dict[str, Any]:
        return {"obs_dim": self.obs_dim, "goal_kwargs": {
            "gamma": self.gamma, "goal_mix": self.goal_mix, "n_step": self.n_step,
            "tau": self.tau, "target_policy_noise": self.target_policy_noise,
            "target_noise_clip": self.target_noise_clip}}

    def _upgrade_saved_options(self) -> None:
        saved = {name: self.__dict__.pop(name) for name in list(self.__dict__) if name in GOAL_CHANGES}
        upgrade(type(self).__name__, saved, GOAL_CHANGES, {}, saved=True)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.goal_reacher.actor.optimizer", "policy.goal_reacher.critic.optimizer"], []

    def _n_step(self) -> int:
        return self.n_step

    def _offline_options(self) -> list[str]:
        future = ["future-state goals (goal_mix[1] > 0)"] if self.goal_mix[1] > 0 else []
        return [*super()._offline_options(), *future]

    def _gradient_step(self, batch: TransitionBatch) -> dict[str, torch.Tensor]:
        return self.policy.goal_reacher.train_step(batch, self._actor_due())

    def _exploration_condition(self, n: int) -> np.ndarray:
        """Goals for online exploration: states already in the replay buffer (the first observation before)."""
        buffer = self.replay_buffer
        if buffer is None or buffer.size() == 0:
            return np.repeat(np.asarray(self._last_obs, np.float32).reshape(-1, self.obs_dim)[:1], n, axis=0)
        idx = np.random.randint(buffer.size(), size=n)
        return buffer.next_observations[idx, 0].astype(np.float32)

    def set_goal(self, goal: np.ndarray) -> None:
        goal = np.asarray(goal, np.float32)
        if goal.shape != (self.obs_dim,):
            raise ValueError(f"goal must have shape ({self.obs_dim},), got {goal.shape}")
        self._goal = goal

    set_task = set_goal

    def infer_task(self, next_observations: np.ndarray, rewards: np.ndarray) -> np.ndarray:
        """The goal for a reward: the sample state with the highest reward."""
        rewards = np.asarray(rewards).reshape(-1)
        if len(rewards) != len(next_observations):
            raise ValueError(f"{len(next_observations)} observations but {len(rewards)} rewards")
        return np.asarray(next_observations, np.float32)[int(np.argmax(rewards))]

    def predict(self, observation: np.ndarray | dict, state: Any = None, episode_start: Any = None,
                deterministic: bool = False, goal: np.ndarray | None = None,
                task: np.ndarray | None = None) -> tuple[np.ndarray, Any]:
        """Action of pi(s; g) for ``goal`` (``task`` is an alias, for the shared zero-shot surface)."""
        cond = next((c for c in (goal, task, self._goal) if c is not None), None)
        return super().predict(self._conditioned(cast(np.ndarray, observation), cond), state, episode_start,
                               deterministic)

    def distance(self, observations: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Symmetric minimal-path distance of Eq. (5), in steps."""
        return self._minpath_distance(self.policy.goal_reacher, observations, goals)
