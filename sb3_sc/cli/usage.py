"""Checks of what a user hands the ``sb3-sc`` command: each mistake becomes a :class:`UsageError` whose
message says what is wrong, and ``sb3_sc.cli.main`` prints it as one line (exit status 2)."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np

import sc_envs
from sb3_sc.common.envs import EnvError, import_modules, is_benchmark, make_env, resolve_env_id
from sb3_sc.zoo import parse_hyperparams

if TYPE_CHECKING:
    from sb3_sc.common.datasets import OfflineDataset
    from sb3_sc.sctd3 import SCTD3


__all__ = ["UsageError", "add_command", "add_env_arguments", "benchmark_id", "count", "dataset_matches", "env_id",
           "env_options", "input_errors", "is_benchmark", "load_model", "make", "reward_function", "tasks"]


class UsageError(Exception):
    """A mistake in the command's input (unknown name, missing or damaged file, mismatched model)."""


def count(text: str) -> int:
    """An argparse type: a whole number >= 1 (transitions, steps, episodes, sizes)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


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
    """The env id ``name``: one of sb3-sc's (or, with ``domains``, the id of a domain name such as
    ``walker``) or any id that Gymnasium knows once ``--import`` modules are imported."""
    try:
        return resolve_env_id(name, domains)
    except EnvError as e:
        raise UsageError(str(e)) from None


def benchmark_id(name: str) -> str:
    """:func:`env_id`, refusing ids other than sb3-sc's own (commands that run named tasks)."""
    env = env_id(name)
    if not is_benchmark(env):
        known = ", ".join(sc_envs.env_ids())
        raise UsageError(f"{env}: this command runs on sb3-sc's envs ({known}); for another env use "
                         "sb3-sc train and sb3-sc evaluate")
    return env


def add_env_arguments(parser: argparse.ArgumentParser, required: bool = True) -> None:
    """``--env`` and what makes it: ``--env-kwargs``, ``--import``, ``--obs-keys``."""
    parser.add_argument("--env", required=required,
                        help="any Gymnasium id, e.g. SC/point_mass_maze-v0, HalfCheetah-v5, PointMaze_UMaze-v3")
    parser.add_argument("--env-kwargs", nargs="+", metavar="KEY:VALUE", help="gym.make keyword arguments (YAML)")
    parser.add_argument("--import", dest="imports", nargs="+", default=[], metavar="MODULE",
                        help="modules that register the env id (gymnasium-robotics ids work without)")
    parser.add_argument("--obs-keys", nargs="+", metavar="KEY",
                        help="Dict observations: the keys the model sees (default: all but the goal keys)")


def env_options(args: argparse.Namespace) -> dict[str, Any]:
    """``make_env``'s keyword arguments from :func:`add_env_arguments`' options, after importing ``--import``."""
    try:
        import_modules(args.imports)
    except EnvError as e:
        raise UsageError(str(e)) from None
    with input_errors():
        kwargs = parse_hyperparams(args.env_kwargs)
    return {"env_kwargs": kwargs, "obs_keys": args.obs_keys}


def make(name: str, **options: Any) -> gym.Env:
    """:func:`~sb3_sc.common.envs.make_env`, its errors as usage errors."""
    try:
        return make_env(name, **options)
    except EnvError as e:
        raise UsageError(str(e)) from None


def tasks(env_ids: Sequence[str], names: Sequence[str] | None, instead: str = "") -> None:
    """Every one of ``names`` is a task of one of ``env_ids``.

    :param instead: what the command offers for an env without named tasks (e.g. ``--reward``), for the message
    """
    foreign = [env for env in env_ids if not is_benchmark(env)]
    if names and foreign:
        raise UsageError(f"--tasks names the tasks of sb3-sc's SC/* envs; {', '.join(foreign)} has none"
                         + (f": {instead}" if instead else ""))
    known = [t for env in env_ids if is_benchmark(env) for t in sc_envs.tasks(sc_envs.domain_of(env))]
    unknown = [t for t in names or () if t not in known]
    if unknown:
        raise UsageError(f"unknown task{'s' * (len(unknown) > 1)} {', '.join(map(repr, unknown))} of "
                         f"{', '.join(env_ids)}; known: {', '.join(dict.fromkeys(known))}")


def reward_function(spec: str) -> Callable[[np.ndarray], np.ndarray]:
    """The function ``MODULE:FUNCTION`` (importable from the current folder): next observations (N, obs_dim)
    -> rewards (N,)."""
    module_name, sep, name = spec.partition(":")
    if not sep or not module_name or not name:
        raise UsageError(f"--reward {spec!r}: expected MODULE:FUNCTION, e.g. my_rewards:run_backward")
    if "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except Exception as e:  # not found, or broken: a syntax error, an import inside it
        raise UsageError(f"--reward {spec}: cannot import module {module_name!r} ({type(e).__name__}: {e})") from None
    fn = getattr(module, name, None)
    if not callable(fn):
        raise UsageError(f"--reward {spec}: module {module_name!r} ({module.__file__}) has no function {name!r}")

    def reward(next_obs: np.ndarray) -> np.ndarray:
        try:
            return cast(Callable[[np.ndarray], np.ndarray], fn)(next_obs)
        except Exception as e:  # the user's code failed: say which function, on what input
            raise UsageError(f"--reward {spec} raised {type(e).__name__}: {e} (on next observations of shape "
                             f"{np.shape(next_obs)})") from e
    return reward


def dataset_matches(data: OfflineDataset, env: str, made: gym.Env | None = None) -> None:
    """``data`` was collected on ``env`` (its recorded env id when it has one, and its shapes)."""
    if data.env_id is not None and not same_dynamics(data.env_id, env):
        raise UsageError(f"{data.path or 'the dataset'}: collected on {data.env_id}, not {env}")
    if made is not None:
        dims = (_dim(made.observation_space), _dim(made.action_space))
    else:
        spec = sc_envs.DOMAINS[sc_envs.domain_of(env)]
        dims = (spec.obs_dim, spec.action_dim)
    shapes = (data.observation_rows.shape[1], data.action_rows.shape[1])
    if shapes != dims:
        raise UsageError(f"{data.path or 'the dataset'}: observations of dim {shapes[0]} and actions of dim "
                         f"{shapes[1]}; {env} has {dims[0]} and {dims[1]}")


def same_dynamics(collected_on: str, env: str) -> bool:
    """Whether data of ``collected_on`` may train or serve ``env``: the same id, or ids of one Gymnasium entry
    point (``PointMaze_UMaze-v3`` data for ``PointMaze_UMazeDense-v3``: only the reward differs; shapes are
    checked apart)."""
    if collected_on == env:
        return True
    if collected_on in sc_envs.env_ids() or env in sc_envs.env_ids() or collected_on not in gym.registry:
        return False
    return bool(gym.spec(collected_on).entry_point == gym.spec(env).entry_point)


def _dim(space: gym.Space) -> int:
    return int(np.prod(space.shape or (0,)))


def load_model(path: str | os.PathLike, env: str | None = None, dataset: OfflineDataset | None = None,
               device: str = "auto", made: gym.Env | None = None) -> SCTD3:
    """The SCTD3 saved at ``path``, checked against the env it is to run on (when given).

    The env it was trained on is the one its dataset folder's ``meta.json`` records; without one its
    observation and action shapes must fit ``env`` (``made``: the env as made, for ids not of sb3-sc). Without
    ``dataset``, the folder it was trained on must still be there (zero-shot inference reads it).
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
        trained = _trained_on(data.get("dataset_path"), obs_shape, action_shape, env, made)  # type: ignore[union-attr]
        if not any(same_dynamics(t, env) for t in trained):
            raise UsageError(f"{path}: this model was trained on {' or '.join(trained)}, not {env}")
        if dataset is not None:
            dataset_matches(dataset, env, made)
    saved = data.get("dataset_path")  # type: ignore[union-attr]
    if dataset is None and not (saved and Path(saved).exists()):  # inference reads its reward samples there
        raise UsageError(f"{path}: the dataset it was trained on ({saved or 'not recorded'}) is not there: pass "
                         "--dataset")
    try:
        return SCTD3.load(path, dataset=dataset, device=device)
    except MemoryError:
        raise
    except Exception as e:
        raise UsageError(f"{path}: not a saved SCTD3 model ({type(e).__name__}: {e})") from e


def _trained_on(dataset_path: str | None, obs_shape: tuple[int, ...], action_shape: tuple[int, ...], env: str,
                made: gym.Env | None) -> list[str]:
    """The env ids a model may have been trained on: the one its dataset folder records, else the envs of
    its shapes (``env`` itself when ``made`` has them)."""
    meta = Path(dataset_path) / "meta.json" if dataset_path else None
    if meta is not None and meta.is_file():
        recorded = json.loads(meta.read_text())
        if recorded.get("env_id"):
            return [recorded["env_id"]]
        if recorded.get("domain") in sc_envs.DOMAINS:
            return [sc_envs.env_id(recorded["domain"])]
    dims = (int(np.prod(obs_shape)), int(np.prod(action_shape)))
    fits = [spec.env_id for spec in sc_envs.DOMAINS.values() if (spec.obs_dim, spec.action_dim) == dims]
    if made is not None and (_dim(made.observation_space), _dim(made.action_space)) == dims:
        fits.append(env)
    return fits or [f"an env of observation shape {obs_shape} and action shape {action_shape}"]
