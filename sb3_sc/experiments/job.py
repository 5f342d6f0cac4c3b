"""One run of the grid: a job, its fields its whole configuration, and its key.

A job trains one algorithm on one env and seed (the oracle: also one task) and evaluates it
(:mod:`sb3_sc.experiments.worker` runs it).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Any

import sc_envs
from sb3_sc.common.envs import is_benchmark

OWN_TASK = "own"
"""The one task of an env that sb3-sc names no tasks for: the env's own reward (a goal env: each episode's own
goal)."""

DEFAULT_FOLDERS = {"out": "results/zero_shot", "runs": "runs/zero_shot", "data": "data/zero_shot"}
"""Where the grid keeps its results (``out``), each job's models and logs (``runs``) and the datasets (``data``),
unless told otherwise."""

KEY_LENGTH = 12
"""Hex digits of a job's key (the end of its name)."""

KEY_SPELLINGS = {"branch_dim": "feature_dim"}
"""``policy_kwargs`` keys that a job's key hashes under the name they had when the first jobs ran, for good: a
rename keeps the keys of jobs already run (and their results) valid."""


def domain_name(env_id: str) -> str:
    """The domain of an ``SC/*`` id (``SC/walker-v0`` -> ``walker``); any other env id as it is: the rows, folders
    and groups of the grid."""
    return sc_envs.domain_of(env_id) if is_benchmark(env_id) else env_id


@dataclass(frozen=True)
class Job:
    """One (algorithm, env, seed) run, or (oracle, env, task, seed); its fields are its whole configuration.

    :param algo: a name in :data:`~sb3_sc.experiments.algorithms.ALGORITHMS`
    :param preset: name of the preset its ``config`` was resolved from
    :param config: the resolved arguments (``n_timesteps`` = gradient steps included)
    :param dataset: how its (shared) dataset was collected: ``steps``, ``policy``, ``seed``
    :param tasks: the tasks it is evaluated on
    :param episodes: evaluation episodes per task
    :param task: the oracle's task (its training reward); None for the others
    """

    algo: str
    env_id: str
    seed: int
    preset: str
    config: dict[str, Any] = field(hash=False)
    dataset: dict[str, Any] = field(hash=False)
    tasks: tuple[str, ...]
    episodes: int
    task: str | None = None

    @property
    def key(self) -> str:
        """Hash of every field (``policy_kwargs`` keys spelt as :data:`KEY_SPELLINGS` says): a job with any other
        setting (a changed preset value too) is another job."""
        fields = asdict(self)
        policy_kwargs = fields["config"].get("policy_kwargs")
        if policy_kwargs:
            fields["config"]["policy_kwargs"] = {KEY_SPELLINGS.get(k, k): v for k, v in policy_kwargs.items()}
        return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:KEY_LENGTH]

    @property
    def name(self) -> str:
        """``<domain>/<algo>/seed<seed>[-<task>]-<key>``: its place under the results and runs folders."""
        task = f"-{self.task}" if self.task else ""
        return f"{domain_name(self.env_id).replace('/', '-')}/{self.algo}/seed{self.seed}{task}-{self.key}"
