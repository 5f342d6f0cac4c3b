"""Hyperparameter presets from ``zoo_configs/``: one rl_zoo3 hyperparameter file per algorithm and preset.

The default preset, ``cpu``, is ``<algo>.yml`` (the name rl_zoo3 gives an algorithm's own
hyperparameters, ``hyperparams/<algo>.yml``), every other preset is ``<algo>_<preset>.yml``
(``sctd3_paper.yml``); each maps env ids to the arguments of the algorithm, as rl_zoo3's ``-conf``
reads them. :func:`load_preset` reads the same files, and ``python -m sb3_sc.zoo train|enjoy``
(:mod:`sb3_sc.zoo.launcher`, which needs rl_zoo3) runs rl_zoo3's own commands on them.
"""

from __future__ import annotations

import inspect
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import yaml

from sb3_sc.common.options import rename_policy_kwargs
from sb3_sc.sctd3 import SCTD3

if TYPE_CHECKING:
    from importlib.abc import Traversable

DEFAULT_PRESET = "cpu"
ZOO_ONLY_KEYS = ("policy",)  # in the files for rl_zoo3's constructor call, not in load_preset's dicts
# preset keys of the experiment runner's oracle (SB3 TD3 on the true reward), not of the agent the preset is for
ORACLE_KEYS = ("oracle_policy",)
# preset keys about the run, not arguments of the agent: its gradient steps, its dataset, the oracle's
RUN_KEYS = ("n_timesteps", "dataset", *ORACLE_KEYS)


def config_folder(config_dir: str | Path | None = None) -> Path | Traversable:
    """``config_dir``, or the installed presets (the package ``sb3_sc.zoo_configs``, from ``zoo_configs/``)."""
    return Path(config_dir) if config_dir else files("sb3_sc.zoo_configs")


def preset_file(algo: str = "sctd3", preset: str = DEFAULT_PRESET,
                config_dir: str | Path | None = None) -> Path | Traversable:
    """The hyperparameter file of ``algo``'s ``preset``: ``<algo>.yml`` for ``cpu``, else ``<algo>_<preset>.yml``."""
    return config_folder(config_dir) / (f"{algo}.yml" if preset == DEFAULT_PRESET else f"{algo}_{preset}.yml")


def presets(algo: str = "sctd3", config_dir: str | Path | None = None) -> list[str]:
    """The presets of ``algo`` that have a file, the default first."""
    names = sorted(f.name[len(algo) + 1:-4] for f in config_folder(config_dir).iterdir()
                   if f.name.startswith(f"{algo}_") and f.name.endswith(".yml"))
    return ([DEFAULT_PRESET] if preset_file(algo, DEFAULT_PRESET, config_dir).is_file() else []) + names


def has_preset(env_id: str, preset: str = DEFAULT_PRESET, algo: str = "sctd3",
               config_dir: str | Path | None = None) -> bool:
    """Whether ``algo``'s ``preset`` file has an entry for ``env_id``."""
    path = preset_file(algo, preset, config_dir)
    return path.is_file() and env_id in yaml.safe_load(path.read_text())


def load_preset(env_id: str, preset: str = DEFAULT_PRESET, algo: str = "sctd3",
                config_dir: str | Path | None = None) -> dict[str, Any]:
    """The ``preset`` arguments of ``algo`` for ``env_id``, as a fresh dict (without the zoo's ``policy``).

    :param config_dir: folder of the preset files; default the installed presets (``sb3_sc.zoo_configs``)
    :raises FileNotFoundError: ``algo`` has no preset file at all
    :raises KeyError: naming the file and the known presets or env ids
    """
    path = preset_file(algo, preset, config_dir)
    if not path.is_file():
        known = presets(algo, config_dir)
        if not known:
            raise FileNotFoundError(f"{path}: no such hyperparameter file")
        raise KeyError(f"{path}: {algo} has no preset {preset!r}; known: {', '.join(known)}")
    config = yaml.safe_load(path.read_text())
    if env_id not in config:
        raise KeyError(f"{path}: no entry for {env_id!r}; known: {', '.join(config)}")
    args = yaml.safe_load(yaml.safe_dump(config[env_id]))  # a deep copy: aliased entries share one dict
    for key in ZOO_ONLY_KEYS:
        args.pop(key, None)
    return args


AUTO_PRESET = "auto"
AUTO_DATASET: dict[str, Any] = {"steps": 200_000, "policy": "random"}
AUTO_BASE = "SC/point_mass_maze-v0"  # the entry whose cpu preset gives auto_preset what it does not derive


def auto_preset(env: gym.Env, n_transitions: int | None = None) -> dict[str, Any]:
    """SCTD3 arguments for an env that no preset names, derived by one rule (not tuned per env).

    - discount: an effective horizon 1 / (1 - gamma) of a tenth of the episode (the env's
      ``max_episode_steps``, 1000 without one), kept within [20, 100] steps: gamma 0.99 for 1000-step
      episodes (as the maze preset), 0.95 for 50-step ones; the goal reacher uses the same
    - clusters: one per 2,000 transitions, within [10, 100] (100 for 200k, as the presets)
    - gradient steps: one per 8 transitions, within [5k, 50k] (25k for 200k)
    - data, when it is collected: 200k transitions of uniform random actions from the env's own resets
    - everything else is the ``cpu`` preset of the maze (networks, latent 50, batch 256, learning rate
      3e-4, the default hindsight mix); the spaces set only the networks' input and output sizes

    :param n_transitions: the dataset's size (default: that of the data the preset collects)
    """
    horizon = (env.spec.max_episode_steps if env.spec is not None else None) or 1000
    n = int(n_transitions or AUTO_DATASET["steps"])
    return {**load_preset(AUTO_BASE), "dataset": dict(AUTO_DATASET),
            "n_timesteps": int(np.clip(n // 8, 5_000, 50_000)),
            "n_clusters": int(np.clip(n // 2_000, 10, 100)),
            "gamma": round(1.0 - 1.0 / float(np.clip(horizon / 10, 20, 100)), 6),
            "goal_reacher_kwargs": {}}


COMPONENT_KWARGS = {"clustering": "clustering_kwargs", "features": "features_kwargs"}
"""SCTD3's swappable components -> the option that holds their arguments."""
COMPONENT_DEFAULTS = {name: inspect.signature(SCTD3).parameters[name].default for name in COMPONENT_KWARGS}


def with_overrides(preset: dict[str, Any], *overrides: dict[str, Any] | None) -> dict[str, Any]:
    """``preset`` with each of ``overrides`` applied in turn; a dict option (``*_kwargs``) is updated key by key,
    so that ``policy_kwargs: {hidden_dim: 64}`` keeps the preset's other network sizes. ``policy_kwargs`` keys
    under an old name (:data:`~sb3_sc.common.options.RENAMED_POLICY_KWARGS`) take their new one, with a warning.
    An override that swaps a component (:data:`COMPONENT_KWARGS`, e.g. ``clustering: None`` for SF) drops the
    arguments of the component it replaces: only the override's own apply."""
    merged: dict[str, Any] = {}
    for given in (preset, *overrides):
        layer = dict(given or {})
        if isinstance(layer.get("policy_kwargs"), dict):
            layer["policy_kwargs"] = rename_policy_kwargs("preset", layer["policy_kwargs"], stacklevel=3)
        for component, kwargs in COMPONENT_KWARGS.items():
            if component in layer and layer[component] != merged.get(component, COMPONENT_DEFAULTS[component]):
                merged.pop(kwargs, None)
        for key, value in layer.items():
            if key.endswith("_kwargs") and isinstance(value, dict) and isinstance(merged.get(key), dict):
                merged[key] = {**merged[key], **value}
            else:
                merged[key] = value
    return merged


def goal_td3_kwargs(preset: dict[str, Any]) -> dict[str, Any]:
    """GoalTD3 arguments that match the goal reacher inside an SCTD3 ``preset`` (the reference agent)."""
    net, goal = preset["policy_kwargs"], preset.get("goal_reacher_kwargs") or {}
    kwargs = {"batch_size": preset["batch_size"], "learning_rate": preset["learning_rate"], "tau": preset["tau"],
              "gamma": goal.get("gamma") or preset["gamma"], "n_step": goal.get("n_step", 1),
              "policy_kwargs": {"hidden_dim": net["hidden_dim"], "branch_dim": net["branch_dim"]}}
    if "goal_mix" in goal:  # else both agents' default
        kwargs["goal_mix"] = tuple(goal["goal_mix"])
    return kwargs


def parse_hyperparams(items: list[str] | None) -> dict[str, Any]:
    """``key:value`` pairs (rl-zoo's ``--hyperparams``), each value parsed as YAML.

    ``["batch_size:512", "clustering_kwargs:{alpha: 0.2}"]`` -> ``{"batch_size": 512, "clustering_kwargs": {...}}``.

    :raises ValueError: naming the item without a ``key:value`` form, or whose value is not YAML
    """
    parsed: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition(":")
        if not sep or not key.strip():
            raise ValueError(f"hyperparameter {item!r}: expected key:value, e.g. learning_rate:1e-4")
        try:
            parsed[key.strip()] = _number_or_yaml(value)
        except yaml.YAMLError as e:
            why = getattr(e, "problem", None) or " ".join(str(e).split())
            raise ValueError(f"hyperparameter {item!r}: its value is not YAML ({why})") from None
    return parsed


def _number_or_yaml(text: str) -> Any:
    """``text`` as a YAML value, but ``1e-4`` as a float (YAML 1.1 reads it as a string)."""
    value = yaml.safe_load(text)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value
