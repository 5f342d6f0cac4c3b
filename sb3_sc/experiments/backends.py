"""Where the grid's jobs run: worker processes on this machine, or a Ray cluster.

Both call :func:`~sb3_sc.experiments.worker.execute` and hand each :class:`JobOutput` to ``on_done``
as soon as it finishes (in this process, which stores it).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import traceback
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.experiments.job import Job
from sb3_sc.experiments.worker import JobOutput, execute

OnDone = Callable[[JobOutput], None]
BACKENDS = ("local", "ray")
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _environ(values: dict[str, str]) -> Iterator[None]:
    """Environment variables set for the block (processes started in it inherit them)."""
    before = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_local(jobs: Sequence[Job], datasets: Mapping[str, OfflineDataset], on_done: OnDone, workers: int = 1,
              device: str = "auto") -> None:
    """Run ``jobs`` here: in this process when ``workers`` is 1, else in that many worker processes
    (spawned, each with one OpenMP/BLAS/torch thread, loading each dataset once from its folder).

    :param datasets: env id -> its dataset (saved: workers load it from ``dataset.path``)
    """
    if workers <= 1:
        for job in jobs:
            on_done(execute(job, datasets[job.env_id], device, threads=1))
        return
    paths = {env: str(data.path) for env, data in datasets.items()}
    queue = deque(jobs)
    with _environ(dict.fromkeys(THREAD_VARIABLES, "1")):
        while queue:  # a pool that a dead worker broke is replaced: the queued jobs go on in a new one
            pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
            try:
                _run_until_broken(pool, queue, paths, on_done, workers, device)
            finally:
                pool.shutdown(wait=True, cancel_futures=True)


def _run_until_broken(pool: ProcessPoolExecutor, queue: deque[Job], paths: Mapping[str, str], on_done: OnDone,
                      workers: int, device: str) -> None:
    """Feed ``pool`` from ``queue`` until the queue is empty or the pool breaks; every job taken from the
    queue reaches ``on_done``. At most ``workers`` jobs are in flight, so that a dead worker takes only those down.
    """
    running: dict[Future[JobOutput], Job] = {}
    broken = False
    while running or (queue and not broken):
        while queue and not broken and len(running) < workers:
            job = queue.popleft()
            try:
                running[pool.submit(execute, job, paths[job.env_id], device, 1)] = job
            except BrokenProcessPool:  # broke before a failed future said so: the job waits for the next pool
                queue.appendleft(job)
                broken = True
        done, _ = wait(running, return_when=FIRST_COMPLETED)
        for future in done:
            job = running.pop(future)
            try:
                output = future.result()
            except BrokenProcessPool:
                broken = True
                output = _died(job)
            except Exception:  # the worker could not hand its output back: this job fails, the grid goes on
                output = _lost(job, "its worker could not hand back its output")
            on_done(output)


def _lost(job: Job, reason: str) -> JobOutput:
    """The output of a job that came back without one: failed (with the traceback and ``reason``), so that a rerun
    retries it."""
    return JobOutput(job, None, {}, 0.0, error=f"{traceback.format_exc()}{reason}")


def _died(job: Job) -> JobOutput:
    """The output of a job whose worker died without returning."""
    return _lost(job, "its worker process died without returning (killed for memory? with several workers, maybe "
                      "another job's worker)")


def run_ray(jobs: Sequence[Job], datasets: Mapping[str, OfflineDataset], on_done: OnDone, address: str | None = None,
            cpus_per_job: float = 1, gpus_per_job: float = 0, device: str = "auto") -> None:
    """Submit ``jobs`` as Ray tasks; datasets travel through Ray's object store (no shared file system).

    Uses the Ray instance this process is already connected to, or connects to ``address``
    (None: start a local one; ``"auto"``: the cluster this machine belongs to), and disconnects
    afterwards only from one it connected to itself. Every node needs sb3_sc installed.

    :param cpus_per_job: Ray CPUs reserved per job (also its torch thread count)
    :param gpus_per_job: Ray GPUs per job (fractions share a GPU); ``device="auto"`` then trains on it
    """
    import ray  # the `ray` extra

    connected = not ray.is_initialized()
    if connected:
        ray.init(address=address, include_dashboard=False)
    try:
        refs = {env: ray.put(datasets[env]) for env in {job.env_id for job in jobs}}
        remote: Any = ray.remote(num_cpus=cpus_per_job, num_gpus=gpus_per_job)(execute)
        pending = [remote.remote(job, refs[job.env_id], device, max(1, int(cpus_per_job))) for job in jobs]
        job_of = dict(zip(pending, jobs))
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            try:
                on_done(ray.get(done[0]))
            except ray.exceptions.RayError:  # its worker died (a job's own error comes back as a JobOutput)
                on_done(_died(job_of[done[0]]))
    finally:
        if connected:
            ray.shutdown()
