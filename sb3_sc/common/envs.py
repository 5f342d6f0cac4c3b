"""Any Gymnasium env as sb3_sc reads it: its id resolved, its Dict observations flattened.

sb3_sc's models read flat Box observations, and relabel rewards from the ``info["physics"]`` that
each step reports. Our ``SC/*`` envs report their physics state there. For a *goal env* (a Dict
observation with ``achieved_goal`` / ``desired_goal``, such as gymnasium-robotics' PointMaze,
AntMaze or Fetch) :class:`GoalObservation` shows the model the other keys, flattened, and reports
the achieved goal as the physics: a dataset collected through it relabels any goal's reward with
the env's own ``compute_reward``. Any other env stores no physics, and its data is relabelled
with reward functions of observations (:meth:`~sb3_sc.common.datasets.OfflineDataset.relabel`).
"""

from __future__ import annotations

import contextlib
import difflib
import functools
import importlib
import io
from collections.abc import Mapping, Sequence
from typing import Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np

import sc_envs
from sb3_sc.common.observations import GOAL_KEYS

__all__ = ["EnvError", "GoalObservation", "has_goals", "import_modules", "is_goal_env", "make_env", "resolve_env_id"]

# packages whose env ids work without --import: registered on the first unknown id
KNOWN_ENV_PACKAGES = ("gymnasium_robotics",)


class EnvError(ValueError):
    """An env id, module, kwargs or observation keys that sb3_sc cannot use (the message says which)."""


def import_modules(modules: Sequence[str]) -> None:
    """Import ``modules`` (each may register Gymnasium ids on import, as third-party env packages do)."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as e:
            raise EnvError(f"cannot import module {name!r} to register its envs: {e}") from e


def resolve_env_id(env_id: str, domains: bool = False, import_option: str = "--import") -> str:
    """``env_id`` if Gymnasium knows it, registering :data:`KNOWN_ENV_PACKAGES`' ids first when it does not.

    :param domains: also take an sb3-sc domain name (``walker`` -> ``SC/walker-v0``)
    :param import_option: the command's option that imports the modules registering envs, for the message
    :raises EnvError: the id is registered by no imported module (with the closest known ids)
    """
    if domains and env_id in sc_envs.DOMAINS:
        return sc_envs.env_id(env_id)
    if env_id in gym.registry:
        return env_id
    for package in KNOWN_ENV_PACKAGES:
        try:
            with contextlib.redirect_stderr(io.StringIO()):  # its release notice, printed on import
                gym.register_envs(importlib.import_module(package))
        except ImportError:
            continue
        if env_id in gym.registry:
            return env_id
    close = difflib.get_close_matches(env_id, list(gym.registry), n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise EnvError(f"unknown env id {env_id!r}: no imported module registers it (pass {import_option} MODULE for "
                   f"the package that does){hint}")


def is_benchmark(env_id: str) -> bool:
    """Whether ``env_id`` is one of sb3-sc's ``SC/*`` envs (named tasks, relabelled from physics)."""
    return env_id in sc_envs.env_ids()


def is_goal_env(space: gym.Space) -> bool:
    """A Dict observation space with both goal keys (:data:`GOAL_KEYS`)."""
    return isinstance(space, gym.spaces.Dict) and all(k in space.spaces for k in GOAL_KEYS)


def has_goals(env: gym.Env) -> bool:
    """Whether ``env`` shows a goal env's goals: its base env has ``compute_reward``, and its observations
    hold the goal keys or it reports them through a :class:`GoalObservation` (a wrapper that filters them
    out, such as ``FilterObservation``, hides them)."""
    if not hasattr(env.unwrapped, "compute_reward"):
        return False
    layer: gym.Env = env
    while not is_goal_env(layer.observation_space):
        if isinstance(layer, GoalObservation):
            return layer.goal_env
        if not isinstance(layer, gym.Wrapper) or layer.observation_space != layer.env.observation_space:
            return False  # the base env, or a wrapper that changed the observations and left the goals out
        layer = layer.env
    return True


def make_env(env_id: str, env_kwargs: Mapping[str, Any] | None = None, obs_keys: Sequence[str] | None = None,
             **kwargs: Any) -> gym.Env:
    """``gym.make(env_id, **env_kwargs, **kwargs)``, its Dict observations flattened by :class:`GoalObservation`.

    :param obs_keys: the Dict keys the model sees (default: every key but the goal keys)
    :raises EnvError: unknown id, kwargs the env does not take, or keys it does not have
    """
    try:
        env = gym.make(resolve_env_id(env_id), **{**(env_kwargs or {}), **kwargs})
    except (TypeError, gym.error.Error) as e:  # a keyword the env does not take, a missing dependency
        raise EnvError(f"{env_id}: {e} (check --env-kwargs)") from e
    if isinstance(env.observation_space, gym.spaces.Dict):
        return GoalObservation(env, obs_keys)
    if obs_keys:
        raise EnvError(f"{env_id} has a {type(env.observation_space).__name__} observation space: obs keys "
                       f"{list(obs_keys)} need a Dict one")
    return env


@functools.lru_cache(maxsize=64)
def env_has_goals(env_id: str) -> bool:
    """Whether the env ``env_id`` (as :func:`make_env` makes it) is a goal env: :func:`has_goals`."""
    env = make_env(env_id)
    try:
        return has_goals(env)
    finally:
        env.close()


class GoalObservation(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """A Dict-observation env as a flat Box env: the model sees ``keys`` flattened in key order.

    The goal keys stay out of the observation (the reward, not the observation, carries the task).
    Where the env has them, each ``info`` gains ``"physics"`` (the achieved goal: what relabels a
    dataset's rewards for any goal) and ``"desired_goal"`` (the episode's goal); the base env's
    ``compute_reward`` relabels them. Its observations being flat, it has no ``compute_reward`` of its
    own (SB3 takes an env with one for a Dict goal env).

    :param keys: the Dict keys the model sees (default: all but the goal keys), each a Box
    """

    def __init__(self, env: gym.Env, keys: Sequence[str] | None = None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, keys=keys)
        gym.Wrapper.__init__(self, env)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Dict):
            raise EnvError(f"GoalObservation needs a Dict observation space, got {space}")
        chosen = sorted(keys) if keys else sorted(k for k in space.spaces if k not in GOAL_KEYS)
        missing = [k for k in chosen if k not in space.spaces]
        if missing:
            raise EnvError(f"observation keys {missing} are not in the env's Dict observation; it has "
                           f"{sorted(space.spaces)}")
        if not chosen:
            raise EnvError(f"the env's Dict observation has only goal keys {sorted(space.spaces)}: nothing to see")
        boxes = {k: space.spaces[k] for k in chosen}
        if not all(isinstance(b, gym.spaces.Box) for b in boxes.values()):
            raise EnvError(f"observation keys {chosen} must all be Box spaces, got {boxes}")
        self.keys = chosen
        self.goal_env = is_goal_env(space)
        low = np.concatenate([cast(gym.spaces.Box, b).low.reshape(-1) for b in boxes.values()])
        high = np.concatenate([cast(gym.spaces.Box, b).high.reshape(-1) for b in boxes.values()])
        self.observation_space = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

    def _flat(self, observation: Mapping[str, Any], info: dict[str, Any]) -> np.ndarray:
        if self.goal_env:
            info["physics"] = np.asarray(observation["achieved_goal"], np.float64).reshape(-1)
            info["desired_goal"] = np.asarray(observation["desired_goal"], np.float64).reshape(-1)
        return np.concatenate([np.asarray(observation[k], np.float32).reshape(-1) for k in self.keys])

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return self._flat(obs, info), info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._flat(obs, info), reward, terminated, truncated, info
