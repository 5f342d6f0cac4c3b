"""A job's execution in a worker (any process or machine): train, evaluate, hand back the files.

A job (:class:`~sb3_sc.experiments.job.Job`) runs in a temporary folder and hands back its files as bytes, so
that the process that launched it (the only writer) stores them: workers need no shared file system.
"""

from __future__ import annotations

import contextlib
import functools
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.envs import is_benchmark, make_env
from sb3_sc.common.machine import describe_machine
from sb3_sc.common.protocols import Predictor, ZeroShotModel
from sb3_sc.common.threads import torch_threads
from sb3_sc.evaluation import evaluate_on_env, evaluate_zero_shot
from sb3_sc.experiments.algorithms import algorithm
from sb3_sc.experiments.job import OWN_TASK, Job

LOG_FILE = "log.txt"  # the job's captured stdout and stderr
ERROR_FILE = "error.txt"  # the traceback of a failed job


@dataclass
class JobOutput:
    """What a worker hands back: the evaluation (None when it failed), its files, its traceback, and the
    machine it ran on (:func:`~sb3_sc.common.machine.describe_machine`, with the job's torch threads and
    device)."""

    job: Job
    tasks: dict[str, dict[str, Any]] | None
    files: dict[str, bytes]
    wall_s: float
    error: str | None = None
    machine: dict[str, Any] | None = None


@functools.lru_cache(maxsize=2)
def _load(path: str) -> OfflineDataset:
    """A worker process keeps the datasets it loaded (jobs of one env follow each other)."""
    return OfflineDataset.load(path)


def evaluate_job(job: Job, model: ZeroShotModel | Predictor) -> dict[str, dict[str, Any]]:
    """``model`` evaluated as the grid evaluates ``job``: its tasks, episodes and seed, handed what its
    algorithm is handed (a task vector, a goal, nothing). On an env that is not sb3-sc's, its one task is the
    env's own reward, or a goal env's own goal at every reset (:func:`~sb3_sc.evaluation.evaluate_on_env`)."""
    if not is_benchmark(job.env_id):
        return {OWN_TASK: evaluate_on_env(model, lambda: make_env(job.env_id), n_episodes=job.episodes,
                                          seed=job.seed)}
    algo = algorithm(job.algo)
    conditions = algo.conditions(job.env_id, job.tasks) if algo.conditions else None
    return evaluate_zero_shot(model, job.env_id, list(job.tasks), n_episodes=job.episodes, seed=job.seed,
                              conditions=conditions)


def execute(job: Job, data: OfflineDataset | str, device: str = "auto", threads: int = 1) -> JobOutput:
    """Train and evaluate ``job``; never raises: a failure comes back with its traceback.

    :param data: the env's dataset, or the folder to load it from
    :param threads: torch threads for the job (restored afterwards)
    """
    start = time.perf_counter()
    algo = algorithm(job.algo)
    with tempfile.TemporaryDirectory(prefix="sb3_sc_job_") as tmp:
        out, tasks, error = Path(tmp), None, None
        with open(out / LOG_FILE, "w") as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log), \
                torch_threads(threads):
            machine: dict[str, Any] | None = None
            try:
                machine = describe_machine(device)  # an unknown device name is the job's failure
                dataset = _load(data) if isinstance(data, str) else data
                tasks = evaluate_job(job, algo.train(job, dataset, out, device))
            except (Exception, SystemExit):  # any failure (a library's sys.exit too) is the job's result, not raised
                error = traceback.format_exc()
                (out / ERROR_FILE).write_text(error)
        files = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    return JobOutput(job, tasks, files, time.perf_counter() - start, error, machine)
