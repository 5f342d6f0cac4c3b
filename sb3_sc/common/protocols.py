"""What the tools above the algorithms (evaluation, wrappers, experiments) use of a trained agent.

:class:`~sb3_sc.SCTD3`, :class:`~sb3_sc.FBTD3` and :class:`~sb3_sc.GoalTD3` are :class:`ZeroShotModel`;
SCTD3 with clusters is also a :class:`ClusteredModel`. Every agent, zero-shot or not, is a :class:`Predictor`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from sb3_sc.common.datasets import OfflineDataset


class Predictor(Protocol):
    """Anything that acts through SB3's ``predict``: an SB3 algorithm, a :class:`ZeroShotModel`, a
    :class:`~sb3_sc.HierarchicalSC`, the experiment grid's random agent. (SB3's own ``PolicyPredictor`` types
    ``observation`` and ``state`` more narrowly than a planning agent's ``predict`` takes them.)"""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        """The actions for ``observation`` and the next recurrent ``state`` (None for a stateless agent)."""


@runtime_checkable
class ZeroShotModel(Protocol):
    """An agent that infers a task from reward samples and acts on it, with no further training."""

    @property
    def obs_dim(self) -> int:
        """The dimension of the env's (flat) observation."""

    @property
    def condition_dim(self) -> int:
        """The dimension of the vector appended to the observation (a task w or a goal)."""

    @property
    def dataset(self) -> OfflineDataset | None:
        """The data it learned from (its reward samples are relabelled from it)."""

    def infer_task(self, next_observations: np.ndarray, rewards: np.ndarray) -> np.ndarray:
        """The task vector (or goal) of the reward whose samples are ``rewards[i]`` = r(``next_observations[i]``)."""

    def set_task(self, task: np.ndarray) -> None:
        """Fix the task used when none is given."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        """SB3's ``predict``, for observations with or without the task appended."""


@runtime_checkable
class ClusteredModel(ZeroShotModel, Protocol):
    """A zero-shot agent whose reward features are clusters (SC): phi(s) one-hot, a cluster per state."""

    @property
    def clustered(self) -> bool:
        """Whether its reward features are clusters (False for SF)."""

    @property
    def task(self) -> np.ndarray | None:
        """The task of :meth:`set_task` (None before one)."""

    def features(self, observations: np.ndarray) -> np.ndarray:
        """phi(s) (n, d)."""

    def cluster(self, observations: np.ndarray) -> np.ndarray:
        """(n,) cluster id of each state."""
