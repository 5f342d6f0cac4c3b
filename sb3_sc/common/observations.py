"""Dict observations as a conditioned model reads them: the goal keys left out, the rest flattened."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

GOAL_KEYS = ("achieved_goal", "desired_goal")
TASK_KEY = "task"


def dict_observation(observation: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray | None]:
    """A Dict observation (of 1-D Boxes, batched or not) as a conditioned model reads it.

    The model sees the keys other than the goal keys (:data:`GOAL_KEYS`: the reward, not the
    observation, carries the task) and ``"task"``, joined in key order, as gymnasium's
    ``FlattenObservation(FilterObservation(env, keys))`` gives them (its Dict spaces sort their keys).

    :return: the model's observation (..., obs_dim) float32 and the ``"task"`` entry (None without one)
    """
    keys = sorted(k for k in observation if k not in (*GOAL_KEYS, TASK_KEY))
    if not keys:
        raise ValueError(f"Dict observation has no key besides {(*GOAL_KEYS, TASK_KEY)}: nothing for the model to see")
    flat = np.concatenate([np.asarray(observation[k], np.float32) for k in keys], -1)
    task = observation.get(TASK_KEY)
    return flat, None if task is None else np.asarray(task, np.float32)
