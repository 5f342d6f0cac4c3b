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
from sb3_sc.common.options import RENAMED_POLICY_KWARGS

KEY_SPELLINGS = {new: old for old, new in RENAMED_POLICY_KWARGS.items()}
"""``policy_kwargs`` keys that a job's key hashes under their old names: a rename keeps the keys of jobs already
run (and their results) valid."""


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
        """Hash of every field: a job with any other setting (a changed preset value too) is another job."""
        fields = asdict(self)
        policy_kwargs = fields["config"].get("policy_kwargs")
        if policy_kwargs:
            fields["config"]["policy_kwargs"] = {KEY_SPELLINGS.get(k, k): v for k, v in policy_kwargs.items()}
        return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:12]

    @property
    def name(self) -> str:
        """``<domain>/<algo>/seed<seed>[-<task>]-<key>``: its place under the results and runs folders."""
        task = f"-{self.task}" if self.task else ""
        return f"{sc_envs.domain_of(self.env_id)}/{self.algo}/seed{self.seed}{task}-{self.key}"
