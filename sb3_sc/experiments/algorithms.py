"""The algorithms of the zero-shot grid, registered by name in one table (:data:`ALGORITHMS`).

Each entry says how to resolve its hyperparameters from a preset, how to train it offline on a
dataset, and what it is given at evaluation: zero-shot agents infer each task from relabelled
reward samples; the references are handed the task (the oracle: trained on its true reward; the
goal reacher: the true goal state). A new algorithm plugs in with one entry.
"""

from __future__ import annotations

import copy
import functools
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3 import TD3
from stable_baselines3.common.logger import configure
from stable_baselines3.td3.policies import TD3Policy

import sc_envs
from sb3_sc import pipeline
from sb3_sc.common.conditioned import ConditionedTD3
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.envs import env_has_goals, is_benchmark, make_env
from sb3_sc.common.protocols import Predictor, ZeroShotModel
from sb3_sc.experiments.job import OWN_TASK, Job
from sb3_sc.exploration import URLBTD3Policy
from sb3_sc.fb import FBTD3
from sb3_sc.goal import GoalTD3
from sb3_sc.sctd3 import SCTD3
from sb3_sc.zoo import AUTO_PRESET, ORACLE_KEYS, RUN_KEYS, goal_td3_kwargs, load_preset, with_overrides
from sc_envs import point_mass_maze, pointmaze

Configure = Callable[[str, str, dict[str, Any]], dict[str, Any]]
Train = Callable[[Job, OfflineDataset, Path, str], ZeroShotModel | Predictor]
Conditions = Callable[[str, Sequence[str]], dict[str, np.ndarray]]

ORACLE_LOG_INTERVAL = 1_000  # gradient steps between the oracle's progress.csv rows
# the oracle's networks by the name a preset's ``oracle_policy`` gives: SB3's ReLU MLP (the default), URLB's DDPG nets
DEFAULT_ORACLE_POLICY = "MlpPolicy"
ORACLE_POLICIES: dict[str, str | type[TD3Policy]] = {DEFAULT_ORACLE_POLICY: "MlpPolicy", "URLBTD3Policy": URLBTD3Policy}
# the temporal latent's horizon and target rate that rank the four-room maze's distances (results/latent_quality/)
TEMPORAL_KWARGS = {"gamma": 0.999, "tau": 0.05}
# a variant's options that drop the preset's goal reacher (a latent learned without one) or its clustering (SF)
NO_GOAL_REACHER: dict[str, Any] = {"goal_reacher_kwargs": None}
NO_CLUSTERS: dict[str, Any] = {"clustering": None}


@dataclass(frozen=True)
class Algorithm:
    """One algorithm of the grid.

    :param configure: (env id, preset name, overrides) -> its resolved arguments, ``n_timesteps``
        (gradient steps) included
    :param train: (job, dataset, run folder, device) -> the trained model, saved as ``<folder>/model.zip``
    :param conditions: (env id, tasks) -> the task vector (or goal) handed to the model per task;
        None: the model infers each task zero-shot from relabelled dataset rewards
    :param per_task: one run per task (trained on that task's reward), else one run for all tasks
    :param reference: a reference, not one of the zero-shot agents that the paper's "percent of the best
        agent" normalisation compares (given the task, as the oracle and the goal reacher, or blind to it, as
        the random policy)
    :param applies: whether the algorithm runs on an env id (the goal reacher needs goal states)
    :param check: raises the ValueError that building the model from a resolved config would raise, before any
        job runs (None: nothing to check ahead)
    """

    configure: Configure
    train: Train
    conditions: Conditions | None = None
    per_task: bool = False
    reference: bool = False
    applies: Callable[[str], bool] = lambda env_id: True
    check: Callable[[dict[str, Any]], None] | None = None


# --- hyperparameters -------------------------------------------------------------------------


def grid_preset(env_id: str, preset: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The SCTD3 ``preset`` of an ``SC/*`` env; on any other env its ``auto`` preset
    (:func:`~sb3_sc.zoo.auto_preset`: the grid's presets name sb3-sc's envs only), sized for the dataset that
    ``overrides`` name (``dataset: {steps: ...}``; default the auto preset's own); a fresh copy each time."""
    if is_benchmark(env_id):
        return load_preset(env_id, preset)
    return copy.deepcopy(_auto_preset(env_id, ((overrides or {}).get("dataset") or {}).get("steps")))


@functools.lru_cache(maxsize=64)
def _auto_preset(env_id: str, n_transitions: int | None) -> dict[str, Any]:
    """The env's auto preset, made once per process (it makes the env to read its spaces and episodes)."""
    return pipeline.preset_args(env_id, AUTO_PRESET, n_transitions=n_transitions)


def _without_oracle_keys(config: dict[str, Any]) -> dict[str, Any]:
    """An agent's config without the oracle's keys: they are not its arguments, nor part of its job's key."""
    return {key: value for key, value in config.items() if key not in ORACLE_KEYS}


def sctd3_config(**variant: Any) -> Configure:
    """The SCTD3 preset with the overrides, then ``variant`` (what makes the algorithm, e.g. clustering=None;
    its dict options merged key by key into the preset's)."""
    def configure(env_id: str, preset: str, overrides: dict[str, Any]) -> dict[str, Any]:
        return _without_oracle_keys(with_overrides(grid_preset(env_id, preset, overrides), overrides, variant))
    return configure


def preset_config(algo: str) -> Configure:
    """The preset of ``zoo_configs/<algo>.yml`` with the overrides."""
    return lambda env_id, preset, overrides: _without_oracle_keys(
        with_overrides(load_preset(env_id, preset, algo=algo), overrides))


def oracle_kwargs(preset: dict[str, Any]) -> dict[str, Any]:
    """SB3 ``TD3`` arguments at the budget of an SCTD3 ``preset``: its gradient steps, batch, learning
    rate, gamma, tau and target smoothing; two hidden layers of its ``hidden_dim``; the actor updated
    every step (``policy_delay=1``, as the zero-shot agents' actors and ExORL's TD3). The preset's
    ``oracle_policy`` (a name in :data:`ORACLE_POLICIES`) picks the networks; without it SB3's
    ``MlpPolicy``, and no ``policy`` key (the jobs keyed before the choice existed keep their keys).

    :raises ValueError: an unknown ``oracle_policy``
    """
    width = preset["policy_kwargs"]["hidden_dim"]
    kwargs = {"n_timesteps": preset["n_timesteps"], "batch_size": preset["batch_size"],
              "learning_rate": preset["learning_rate"], "gamma": preset["gamma"], "tau": preset["tau"],
              "target_policy_noise": preset["target_policy_noise"], "target_noise_clip": preset["target_noise_clip"],
              "policy_delay": 1, "policy_kwargs": {"net_arch": [width, width]}}
    policy = preset.get("oracle_policy", DEFAULT_ORACLE_POLICY)
    if policy not in ORACLE_POLICIES:
        raise ValueError(f"preset key oracle_policy: unknown {policy!r}; known: {', '.join(ORACLE_POLICIES)}")
    return kwargs if policy == DEFAULT_ORACLE_POLICY else {**kwargs, "policy": policy}


def _oracle_config(env_id: str, preset: str, overrides: dict[str, Any]) -> dict[str, Any]:
    return oracle_kwargs(with_overrides(grid_preset(env_id, preset, overrides), overrides))


def _goal_config(env_id: str, preset: str, overrides: dict[str, Any]) -> dict[str, Any]:
    resolved = with_overrides(load_preset(env_id, preset), overrides)
    return {"n_timesteps": resolved["n_timesteps"], **goal_td3_kwargs(resolved)}


# --- training --------------------------------------------------------------------------------


def _without_steps(config: dict[str, Any]) -> tuple[int, dict[str, Any]]:
    """A job config's gradient steps, and the rest without the run's keys (:data:`~sb3_sc.zoo.RUN_KEYS`): the
    algorithm's arguments."""
    return int(config["n_timesteps"]), {key: value for key, value in config.items() if key not in RUN_KEYS}


def _check_sctd3(config: dict[str, Any]) -> None:
    SCTD3.check_options(**{key: value for key, value in config.items() if key not in RUN_KEYS})


def sctd3_variant(**variant: Any) -> Algorithm:
    """An SCTD3 variant of the grid: the preset with ``variant`` (:func:`sctd3_config`), checked ahead."""
    return Algorithm(sctd3_config(**variant), _train_sctd3, check=_check_sctd3)


def _train_sctd3(job: Job, data: OfflineDataset, out: Path, device: str) -> SCTD3:
    steps, kwargs = _without_steps(job.config)
    return pipeline.train(job.env_id, data, out, preset=job.preset, steps=steps, seed=job.seed, device=device,
                            **kwargs)


def _fit(model: ConditionedTD3, steps: int, out: Path) -> ConditionedTD3:
    """Offline ``learn`` (one timestep = one gradient step), logged to ``progress.csv``, saved to ``model.zip``."""
    model.set_logger(configure(str(out), ["csv"]))
    model.learn(steps)
    model.save(out / "model.zip")
    return model


def zero_shot_class(cls: type[ConditionedTD3]) -> Train:
    """Train a zero-shot class (``cls("MlpPolicy", env, dataset=...)``, offline ``learn``) from its preset."""
    def train(job: Job, data: OfflineDataset, out: Path, device: str) -> ConditionedTD3:
        steps, kwargs = _without_steps(job.config)
        model = cls("MlpPolicy", make_env(job.env_id), dataset=data, seed=job.seed, device=device, verbose=0,
                    **kwargs)
        return _fit(model, steps, out)
    return train


class UniformRandomAgent:
    """Uniformly random actions, whatever the observation: the floor every trained agent must clear.

    :param action_space: a Box action space
    :param seed: seeds the action draws (the same seed gives the same actions)
    :param obs_dim: the size of one flat observation, so that ``predict`` tells one observation from a batch
        (None: every observation is a batch)
    """

    def __init__(self, action_space: gym.spaces.Box, seed: int = 0, obs_dim: int | None = None) -> None:
        self.action_space, self.obs_dim = action_space, obs_dim
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """One uniform action per row of a batched ``observation``, or one action for one observation
        (SB3's ``predict`` signature)."""
        observation = np.asarray(observation)
        single = self.obs_dim is not None and observation.shape == (self.obs_dim,)
        shape = (1 if single else len(observation), *self.action_space.shape)
        actions = self.rng.uniform(self.action_space.low, self.action_space.high, shape).astype(self.action_space.dtype)
        return (actions[0] if single else actions), None


def _train_random(job: Job, data: OfflineDataset, out: Path, device: str) -> UniformRandomAgent:
    env = make_env(job.env_id)
    env.close()
    obs_dim = int(np.prod(env.observation_space.shape or (0,)))
    return UniformRandomAgent(cast(gym.spaces.Box, env.action_space), job.seed, obs_dim)


def oracle_model(env_id: str, data: OfflineDataset, task: str, config: dict[str, Any], seed: int,
                 out: str | os.PathLike, device: str = "auto") -> TD3:
    """SB3's ``TD3``, untrained, whose replay buffer is ``data`` relabelled with ``task``'s true reward
    (ExORL's oracle; :data:`~sb3_sc.experiments.job.OWN_TASK`: the rewards the env returned during collection);
    it logs to ``out/progress.csv``.

    :param config: :func:`oracle_kwargs` (its ``n_timesteps`` is not used here: :func:`fit_oracle` takes the steps)
    """
    if task == OWN_TASK:
        return offline_td3(make_env(env_id), data, data.relabel(None), config, seed, out, device)
    return offline_td3(gym.make(env_id, task=task), data, data.relabel(task), config, seed, out, device)


def offline_td3(env: gym.Env, data: OfflineDataset, rewards: np.ndarray, config: dict[str, Any], seed: int,
                out: str | os.PathLike, device: str = "auto") -> TD3:
    """SB3's ``TD3``, untrained, on ``env``'s spaces, whose replay buffer is ``data`` with ``rewards``; it logs
    to ``out/progress.csv`` (the oracle of any env, given its reward).

    :param config: :func:`oracle_kwargs`
    """
    _, kwargs = _without_steps(config)
    policy = ORACLE_POLICIES[kwargs.pop("policy", DEFAULT_ORACLE_POLICY)]
    spaces = cast(gym.spaces.Box, env.observation_space), cast(gym.spaces.Box, env.action_space)
    model = TD3(policy, env, buffer_size=1, learning_starts=0, seed=seed, device=device, verbose=0, **kwargs)
    model.replay_buffer = data.to_replay_buffer(*spaces, rewards=rewards, device=str(model.device))
    model.set_logger(configure(str(out), ["csv"]))
    return model


def fit_oracle(model: TD3, steps: int) -> None:
    """``steps`` more offline gradient steps on the model's replay buffer, logged every 1,000."""
    for done in range(0, steps, ORACLE_LOG_INTERVAL):
        model.train(gradient_steps=min(ORACLE_LOG_INTERVAL, steps - done), batch_size=model.batch_size)
        model.logger.record("time/gradient_steps", model._n_updates)
        model.logger.dump(step=model._n_updates)


def train_oracle(env_id: str, data: OfflineDataset, task: str, config: dict[str, Any], seed: int,
                 out: str | os.PathLike, device: str = "auto") -> TD3:
    """The oracle of ``task`` (:func:`oracle_model`) trained for the config's ``n_timesteps`` gradient steps
    (no env steps), saved to ``out/model.zip``."""
    steps, _ = _without_steps(config)
    model = oracle_model(env_id, data, task, config, seed, out, device)
    fit_oracle(model, steps)
    model.save(Path(out) / "model.zip")
    return model


def oracle_task(job: Job) -> str:
    """The task whose true reward an oracle job trains on.

    :raises ValueError: a job without one (only the oracle's jobs are per task)
    """
    if job.task is None:
        raise ValueError(f"oracle job {job.name} has no task")
    return job.task


def _train_oracle_job(job: Job, data: OfflineDataset, out: Path, device: str) -> TD3:
    return train_oracle(job.env_id, data, oracle_task(job), job.config, job.seed, out, device)


# --- what the references are handed ----------------------------------------------------------


def goal_state(domain: str, task: str) -> np.ndarray:
    """The goal observation (x, y, 0, 0) of a maze task: its target position, at rest."""
    if domain == "point_mass_maze":
        xy = np.asarray(point_mass_maze.task_target(task))
    elif domain.startswith("pointmaze-"):
        xy = pointmaze.task_goal(domain.removeprefix("pointmaze-"), task)
    else:
        raise ValueError(f"{domain} has no goal states (only the mazes do)")
    return np.array([*xy, 0.0, 0.0], np.float32)


def _true_goals(env_id: str, tasks: Sequence[str]) -> dict[str, np.ndarray]:
    domain = sc_envs.domain_of(env_id)
    return {task: goal_state(domain, task) for task in tasks}


def _no_condition(env_id: str, tasks: Sequence[str]) -> dict[str, np.ndarray]:
    """An empty condition per task: the episode loop then feeds the plain observation (the oracle's input)."""
    return {task: np.zeros(0, np.float32) for task in tasks}


def _is_maze(env_id: str) -> bool:
    return is_benchmark(env_id) and sc_envs.geometry(sc_envs.domain_of(env_id)) is not None


def _has_one_reward(env_id: str) -> bool:
    """An env with one reward per task: not a goal env, whose goal changes every episode."""
    return is_benchmark(env_id) or not env_has_goals(env_id)


ALGORITHMS: dict[str, Algorithm] = {
    "sc": sctd3_variant(features="minpath", clustering="kmeans"),  # the paper's SC+Minpath
    "sc-lap": sctd3_variant(features="laplacian", **NO_GOAL_REACHER),
    "sf-minpath": sctd3_variant(**NO_CLUSTERS),
    "sf-lap": sctd3_variant(features="laplacian", **NO_GOAL_REACHER, **NO_CLUSTERS),
    "sc-graph": sctd3_variant(features="graph", clustering="kmeans"),
    "sc-temporal": sctd3_variant(features="temporal", clustering="kmeans", features_kwargs=TEMPORAL_KWARGS,
                                 **NO_GOAL_REACHER),
    "fb": Algorithm(preset_config("fbtd3"), zero_shot_class(FBTD3), applies=is_benchmark),
    "goal": Algorithm(_goal_config, zero_shot_class(GoalTD3), conditions=_true_goals, reference=True, applies=_is_maze),
    "oracle": Algorithm(_oracle_config, _train_oracle_job, conditions=_no_condition, per_task=True, reference=True,
                        applies=_has_one_reward),
    "random": Algorithm(lambda env_id, preset, overrides: {"n_timesteps": 0}, _train_random,
                        conditions=_no_condition, reference=True),
}
"""Name -> algorithm. sc/sc-lap/sf-minpath/sf-lap: SCTD3's 2x2 grid of features x clustering; sc-graph,
sc-temporal: SC on the latents that know the walls (``features="graph"``, ``"temporal"``; not in the paper's
grid), on any env, sc-temporal with the horizon measured on the four-room maze (:data:`TEMPORAL_KWARGS`; untested
on the DMC domains);
fb: FBTD3 (Touati et al. 2023) from zoo_configs/fbtd3.yml (sb3-sc's envs); goal: GoalTD3 handed the true goal
(mazes only); oracle: SB3 TD3 given the true reward, one per task (on another env: its own reward; none on a
goal env); random: uniform actions (the floor). On an env that is not sb3-sc's, the SCTD3 variants train at
its ``auto`` preset."""

PAPER_GRID = ("sc", "sc-lap", "sf-minpath", "sf-lap", "fb", "goal", "oracle", "random")
"""The paper's comparison (Figures 5-6, Appendix C.3) with its references: the grid's default."""

SWEEP_SEPARATOR = "@"


def algorithm(name: str) -> Algorithm:
    """The algorithm called ``name``: a name of :data:`ALGORITHMS`, or a swept variant ``<algo>@<key>=<value>``
    (e.g. ``sc@latent_dim=25``: SC with the preset's ``latent_dim`` set to 25; the value read as YAML). A variant is
    its own algorithm in the grid (its own jobs, keys and report rows), rebuilt from its name in any process.

    :raises ValueError: an unknown algorithm, or a variant name without ``key=value``
    """
    base, separator, setting = name.partition(SWEEP_SEPARATOR)
    if base not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {base!r}; known: {', '.join(ALGORITHMS)}")
    if not separator:
        return ALGORITHMS[name]
    key, equals, text = setting.partition("=")
    if not equals or not key:
        raise ValueError(f"swept algorithm {name!r}: expected <algo>{SWEEP_SEPARATOR}<key>=<value>")
    value = yaml.safe_load(text)
    parent = ALGORITHMS[base]
    return replace(parent, configure=lambda env_id, preset, overrides: parent.configure(
        env_id, preset, with_overrides(overrides, {key: value})))


def sweep(algos: Sequence[str], axis: str) -> list[str]:
    """``algos`` swept along ``axis`` = ``key:v1,v2,...`` (rl-zoo's key:value form): one variant per value and
    algorithm, ``sc`` -> ``sc@latent_dim=25``, ``sc@latent_dim=50``, ... (references, given the task, stay as they
    are: their results are the sweep's yardstick).

    :raises ValueError: an axis without ``key:values``
    """
    key, colon, values = axis.partition(":")
    if not colon or not key or not values:
        raise ValueError(f"sweep {axis!r}: expected key:v1,v2,... e.g. latent_dim:25,50,100,200")
    swept = []
    for name in algos:
        if algorithm(name).reference:  # raises for an unknown name
            swept.append(name)
        else:
            swept += [f"{name}{SWEEP_SEPARATOR}{key}={value.strip()}" for value in values.split(",")]
    return swept
