"""Benchmark environments of sb3_sc: the URLB domains and gymnasium-robotics PointMaze.

``import sc_envs`` (or ``import sb3_sc``) registers the ``SC/*`` ids by entry-point string: mujoco,
dm_control and gymnasium-robotics are imported (and ``MUJOCO_GL`` set) when an env is made, or when
a robot's rewards are relabelled. Every env takes ``task=`` (reward 0 without), reports the physics
state in ``info["physics"]``, and has a batched relabelling function ``reward_fn(domain, task)``
over stored physics states.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from sc_envs import point_mass_maze, pointmaze
from sc_envs.geometry import MazeGeometry

__all__ = ["DOMAINS", "DomainSpec", "domain_of", "env_id", "geometry", "register", "reward_fn", "success_fn", "tasks"]


@dataclass(frozen=True)
class DomainSpec:
    """Shapes, episode length and task names (in benchmark order) of a domain; ``state_dim`` is the physics state's."""

    env_id: str
    obs_dim: int
    action_dim: int
    state_dim: int
    episode_steps: int
    tasks: tuple[str, ...]


DOMAINS: dict[str, DomainSpec] = {
    "point_mass_maze": DomainSpec("SC/point_mass_maze-v0", 4, 2, 4, 1000, point_mass_maze.TASKS),
    "walker": DomainSpec("SC/walker-v0", 24, 6, 18, 1000, ("stand", "walk", "run", "flip")),
    "cheetah": DomainSpec("SC/cheetah-v0", 17, 6, 18, 1000, ("walk", "run", "walk_backward", "run_backward")),
    "quadruped": DomainSpec("SC/quadruped-v0", 78, 12, 57, 1000, ("stand", "walk", "run", "jump")),
    **{
        f"pointmaze-{name}": DomainSpec(f"SC/pointmaze-{name}-v0", 4, 2, 4, pointmaze.EPISODE_STEPS[name],
                                        pointmaze.tasks(name))
        for name in pointmaze.MAPS
    },
}


def _check_domain(domain: str) -> DomainSpec:
    if domain not in DOMAINS:
        raise ValueError(f"Unknown domain {domain!r}; known domains: {', '.join(DOMAINS)}")
    return DOMAINS[domain]


def env_id(domain: str) -> str:
    """The registered Gymnasium id of ``domain``."""
    return _check_domain(domain).env_id


def env_ids() -> tuple[str, ...]:
    """The ``SC/*`` ids of every domain."""
    return tuple(spec.env_id for spec in DOMAINS.values())


def domain_of(env_id_or_domain: str) -> str:
    """The domain of an ``SC/*`` id (a domain name is returned unchanged)."""
    if env_id_or_domain in DOMAINS:
        return env_id_or_domain
    for name, spec in DOMAINS.items():
        if spec.env_id == env_id_or_domain:
            return name
    raise ValueError(f"{env_id_or_domain!r} is neither an SC/* env id nor a domain; known: {', '.join(DOMAINS)}")


def tasks(domain: str) -> tuple[str, ...]:
    """Task names of ``domain``, in benchmark order."""
    return _check_domain(domain).tasks


def reward_fn(domain: str, task: str) -> Callable[[np.ndarray], np.ndarray]:
    """A function mapping stored physics states (N, state_dim) to rewards (N,) float32.

    Equal to ExORL's relabelling: the maze's control term is taken at ctrl = 0; for walker,
    cheetah and quadruped it is the step reward (these import mujoco, to recompute the physics).
    """
    spec = _check_domain(domain)
    if task not in tasks(domain):
        raise ValueError(f"Unknown {domain} task {task!r}; known tasks: {', '.join(tasks(domain))}")

    def check(states: np.ndarray) -> np.ndarray:
        states = np.asarray(states)
        if states.ndim != 2 or states.shape[1] != spec.state_dim:
            raise ValueError(f"{domain} physics states must have shape (N, {spec.state_dim}), got {states.shape}")
        return states

    if domain == "point_mass_maze":
        return lambda s: point_mass_maze.physics_reward(check(s), task).astype(np.float32)
    if domain.startswith("pointmaze-"):
        map_name = domain.removeprefix("pointmaze-")
        return lambda s: pointmaze.physics_reward(map_name, task, check(s)).astype(np.float32)
    from sc_envs import dmc  # mujoco and dm_control: imported when a robot's reward is first asked for

    return lambda s: dmc.reward_from_quantities(domain, task, dmc.physics_quantities(domain, check(s))).astype(
        np.float32
    )


def success_fn(domain: str, task: str) -> Callable[[np.ndarray], np.ndarray] | None:
    """For goal tasks, a function of physics states (N, state_dim) -> (N,) bool "at the goal"; else None."""
    if task not in tasks(domain):
        raise ValueError(f"Unknown {domain} task {task!r}; known tasks: {', '.join(tasks(domain))}")
    if domain == "point_mass_maze":
        return lambda s: point_mass_maze.success(s, task)
    if domain.startswith("pointmaze-"):
        return lambda s: pointmaze.physics_reward(domain.removeprefix("pointmaze-"), task, s) > 0
    return None


def geometry(domain: str) -> MazeGeometry | None:
    """Free space of a maze domain (None for the robots)."""
    _check_domain(domain)
    if domain == "point_mass_maze":
        return point_mass_maze.GEOMETRY
    if domain.startswith("pointmaze-"):
        return pointmaze.geometry(domain.removeprefix("pointmaze-"))
    return None


def register() -> None:
    """Register every ``SC/*`` id with Gymnasium (idempotent)."""
    for name, spec in DOMAINS.items():
        if spec.env_id in gym.registry:
            continue
        if name.startswith("pointmaze-"):
            gym.register(spec.env_id, entry_point="sc_envs.pointmaze:FlatPointMaze",
                         kwargs={"maze": name.removeprefix("pointmaze-")}, max_episode_steps=spec.episode_steps)
        else:
            gym.register(spec.env_id, entry_point="sc_envs.gym_env:URLBEnv", kwargs={"domain": name},
                         max_episode_steps=spec.episode_steps)


register()
