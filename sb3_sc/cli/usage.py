"""Checks of what a user hands the ``sb3-sc`` command: each mistake becomes a :class:`UsageError` whose
message says what is wrong, and ``sb3_sc.cli.main`` prints it as one line (exit status 2)."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

import sc_envs

if TYPE_CHECKING:
    from sb3_sc.common.datasets import OfflineDataset
    from sb3_sc.sctd3 import SCTD3


__all__ = ["UsageError", "add_command", "dataset_matches", "env_id", "input_errors", "load_model", "tasks"]


class UsageError(Exception):
    """A mistake in the command's input (unknown name, missing or damaged file, mismatched model)."""


def add_command(sub: Any, name: str, help: str, example: str, **kwargs: Any) -> argparse.ArgumentParser:
    """Add the subcommand ``name`` to the subparsers ``sub``; its ``--help`` ends with ``example``."""
    return sub.add_parser(name, help=help, epilog=f"example:\n  {example}",
                          formatter_class=argparse.RawDescriptionHelpFormatter, **kwargs)


@contextmanager
def input_errors() -> Iterator[None]:
    """Inside, the ``ValueError``/``KeyError`` of functions that resolve the user's input (presets,
    ``--hyperparams``, grids) are usage errors, with their message."""
    try:
        yield
    except (ValueError, KeyError) as e:
        message = e.args[0] if isinstance(e, KeyError) and e.args else str(e)  # str(KeyError) quotes it
        raise UsageError(message) from e


def env_id(name: str, domains: bool = False) -> str:
    """The benchmark env id ``name`` (or, with ``domains``, the id of a domain name such as ``walker``)."""
    ids = [spec.env_id for spec in sc_envs.DOMAINS.values()]
    if name in ids:
        return name
    if domains and name in sc_envs.DOMAINS:
        return sc_envs.env_id(name)
    known = ", ".join(ids) + (" (or their domain names)" if domains else "")
    if name in gym.registry:
        raise UsageError(f"{name} is not one of sb3-sc's envs (they report the physics states that relabel "
                         f"rewards): {known}")
    raise UsageError(f"unknown env id {name!r}; known: {known}")


def tasks(env_ids: Sequence[str], names: Sequence[str] | None) -> None:
    """Every one of ``names`` is a task of one of ``env_ids``."""
    known = [t for env in env_ids for t in sc_envs.tasks(sc_envs.domain_of(env))]
    unknown = [t for t in names or () if t not in known]
    if unknown:
        raise UsageError(f"unknown task{'s' * (len(unknown) > 1)} {', '.join(map(repr, unknown))} of "
                         f"{', '.join(env_ids)}; known: {', '.join(dict.fromkeys(known))}")


def dataset_matches(data: OfflineDataset, env: str) -> None:
    """``data`` was collected on ``env`` (its domain when it records one, else its shapes)."""
    spec = sc_envs.DOMAINS[sc_envs.domain_of(env)]
    shapes = (data.observation_rows.shape[1], data.action_rows.shape[1])
    if data.domain is not None and sc_envs.env_id(data.domain) != env:
        raise UsageError(f"{data.path or 'the dataset'}: collected on {sc_envs.env_id(data.domain)}, not {env}")
    if shapes != (spec.obs_dim, spec.action_dim):
        raise UsageError(f"{data.path or 'the dataset'}: observations of dim {shapes[0]} and actions of dim "
                         f"{shapes[1]}; {env} has {spec.obs_dim} and {spec.action_dim}")


def load_model(path: str | os.PathLike, env: str | None = None, dataset: OfflineDataset | None = None,
               device: str = "auto") -> SCTD3:
    """The SCTD3 saved at ``path``, checked against the env it is to run on (when given).

    The env it was trained on is the domain of the dataset it was trained from (``meta.json`` of
    its folder); without one its observation and action shapes must fit ``env``.
    """
    from stable_baselines3.common.save_util import load_from_zip_file

    from sb3_sc.sctd3 import SCTD3

    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{path}: no such model file")
    try:
        data, _, _ = load_from_zip_file(path, device="cpu")
        obs_shape, action_shape = data["observation_space"].shape, data["action_space"].shape  # type: ignore[index]
    except Exception as e:  # whatever a damaged or foreign file raises
        raise UsageError(f"{path}: not a saved SCTD3 model ({type(e).__name__}: {e})") from e
    if env is not None:
        trained = _trained_on(data.get("dataset_path"), obs_shape, action_shape)  # type: ignore[union-attr]
        if env not in trained:
            raise UsageError(f"{path}: this model was trained on {' or '.join(trained)}, not {env}")
        if dataset is not None:
            dataset_matches(dataset, env)
    try:
        return SCTD3.load(path, dataset=dataset, device=device)
    except MemoryError:
        raise
    except Exception as e:
        raise UsageError(f"{path}: not a saved SCTD3 model ({type(e).__name__}: {e})") from e


def _trained_on(dataset_path: str | None, obs_shape: tuple[int, ...], action_shape: tuple[int, ...]) -> list[str]:
    """The env ids a model may have been trained on: its dataset folder's domain, else the envs of its shapes."""
    meta = Path(dataset_path) / "meta.json" if dataset_path else None
    if meta is not None and meta.is_file():
        domain = json.loads(meta.read_text()).get("domain")
        if domain in sc_envs.DOMAINS:
            return [sc_envs.env_id(domain)]
    dims = (int(np.prod(obs_shape)), int(np.prod(action_shape)))
    fits = [spec.env_id for spec in sc_envs.DOMAINS.values() if (spec.obs_dim, spec.action_dim) == dims]
    return fits or [f"an env of observation shape {obs_shape} and action shape {action_shape}"]
