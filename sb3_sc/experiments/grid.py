"""The zero-shot grid: algorithms x envs x seeds (the oracle also x tasks), resumable, then its report.

Each env's dataset is collected once, before any job starts, and shared by every algorithm.
A job's result is written (atomically) as soon as it finishes, under ``<out>/jobs/<job name>.json``
where the name ends in the hash of the job's whole configuration; a rerun skips the jobs whose
result exists, so a killed grid resumes where it stopped and a changed preset value reruns
only what it changes. Models and logs go to ``<runs>/<job name>/``; a failed job leaves its
traceback there (``error.txt``), is reported, and is retried by the next run.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import re
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

import sc_envs
from sb3_sc import pipeline
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.envs import is_benchmark, resolve_env_id
from sb3_sc.common.io import atomic_directory, write_json
from sb3_sc.experiments import backends
from sb3_sc.experiments.algorithms import ALGORITHMS, DEFAULT_ORACLE_POLICY, SWEEP_SEPARATOR, algorithm, grid_preset
from sb3_sc.experiments.grid_report import write_report
from sb3_sc.experiments.job import DEFAULT_FOLDERS, KEY_LENGTH, OWN_TASK, Job, domain_name
from sb3_sc.experiments.provenance import git_revision
from sb3_sc.experiments.scores import REPS
from sb3_sc.experiments.worker import ERROR_FILE, JobOutput, execute
from sb3_sc.zoo import AUTO_PRESET, presets, with_overrides

DATASET_SEED = 0  # datasets are seed-independent: every seed of every algorithm trains on the same data


def split_overrides(overrides: dict[str, Any] | None, algos: Sequence[str]) -> tuple[dict[str, Any],
                                                                                      dict[str, dict[str, Any]]]:
    """``{"n_timesteps": 300, "fb.batch_size": 64}`` -> general ``{"n_timesteps": 300}``, per algorithm
    ``{"fb": {"batch_size": 64}}``: a key ``<algo>.<name>`` overrides ``name`` for that algorithm only (``<algo>``:
    a name of :data:`~sb3_sc.experiments.algorithms.ALGORITHMS` or a swept variant in ``algos``, e.g.
    ``sc@learning_rate=0.001.batch_size``)."""
    general: dict[str, Any] = {}
    scoped: dict[str, dict[str, Any]] = {name: {} for name in algos}
    owners = sorted({*algos, *ALGORITHMS}, key=len, reverse=True)  # the longest name that prefixes a key owns it
    for key, value in (overrides or {}).items():
        owner = next((name for name in owners if key.startswith(f"{name}.")), None)
        if owner is None:
            general[key] = value
        else:
            scoped.setdefault(owner, {})[key[len(owner) + 1:]] = value
    return general, scoped


def dataset_spec(env_id: str, preset: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """How the env's shared dataset is collected: the SCTD3 preset's ``dataset`` entry (or its override).

    :raises ValueError: an override of ``dataset`` without ``steps`` or ``policy`` (it replaces the whole entry)
    """
    spec = with_overrides(grid_preset(env_id, preset, overrides), overrides)["dataset"]
    missing = [k for k in ("steps", "policy") if k not in spec]
    if missing:
        raise ValueError(f"{env_id}: the dataset entry {spec} lacks {' and '.join(missing)} (an override of `dataset` "
                         "replaces the preset's whole entry: give both, e.g. dataset: {steps: 50000, policy: rnd})")
    return {**spec, "seed": DATASET_SEED}


def dataset_folder(root: str | os.PathLike, env_id: str, spec: dict[str, Any]) -> Path:
    """``<root>/<domain or env id>_<policy>_<steps>-<hash of the spec>``: one folder per collection spec."""
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:8]
    name = domain_name(env_id).replace("/", "-")
    return Path(root) / f"{name}_{spec['policy']}_{spec['steps']}-{digest}"


def eval_tasks(env_id: str, tasks: Sequence[str] | None) -> tuple[str, ...]:
    """The env's tasks in benchmark order, only those named in ``tasks`` when given; an env that is not sb3-sc's
    has one, :data:`~sb3_sc.experiments.job.OWN_TASK` (``tasks`` names sb3-sc's tasks: it has none of them)."""
    if not is_benchmark(env_id):
        return (OWN_TASK,)
    names = sc_envs.tasks(sc_envs.domain_of(env_id))
    chosen = tuple(t for t in names if tasks is None or t in tasks)
    if not chosen:
        raise ValueError(f"none of the tasks {list(tasks or [])} is a task of {env_id}; known: {', '.join(names)}")
    return chosen


def make_jobs(envs: Sequence[str], algos: Sequence[str], seeds: Sequence[int], preset: str = "cpu",
              overrides: dict[str, Any] | None = None, tasks: Sequence[str] | None = None,
              episodes: int = 10) -> list[Job]:
    """Every job of the grid (algorithms that do not apply to an env, e.g. the goal reacher off the mazes,
    are left out there). On an env that is not sb3-sc's, the jobs are of its ``auto`` preset, whatever ``preset``.

    :param overrides: preset values for all algorithms; ``<algo>.<key>`` for one
    :param tasks: evaluate (and train oracles) on these task names only (default: all of each env)
    """
    for name in algos:
        algorithm(name)  # raises for an unknown name
    if preset not in (*presets(), AUTO_PRESET):  # an env that is not sb3-sc's would run at `auto` whatever it says
        raise ValueError(f"unknown preset {preset!r}; known: {', '.join(presets())}, {AUTO_PRESET} (envs that are "
                         "not sb3-sc's)")
    general, scoped = split_overrides(overrides, algos)
    jobs = []
    for env in envs:
        env_id = resolve_env_id(env, domains=True)
        env_preset = preset if is_benchmark(env_id) else AUTO_PRESET
        spec, chosen = dataset_spec(env_id, preset, general), eval_tasks(env_id, tasks)
        collection = {k: v for k, v in spec.items() if k != "seed"}  # what a preset's `dataset` entry holds
        for name in algos:
            algo = algorithm(name)
            if not algo.applies(env_id):
                continue
            base = name.partition(SWEEP_SEPARATOR)[0]  # a swept variant takes its algorithm's scoped overrides
            config = algo.configure(env_id, env_preset, {**general, **scoped.get(base, {}), **scoped[name]})
            if algo.check is not None:
                try:
                    algo.check(config)
                except ValueError as e:
                    raise ValueError(f"{name} on {env_id}: {e}") from e
            if config.get("dataset", collection) != collection:
                raise ValueError(f"{name} on {env_id}: its preset's dataset {config['dataset']} is not the grid's "
                                 f"{collection} (every algorithm of an env trains on one dataset: override `dataset`, "
                                 f"not `{name}.dataset`, and keep zoo_configs' entries equal)")
            for seed in seeds:
                for task in chosen if algo.per_task else (None,):
                    jobs.append(Job(name, env_id, seed, env_preset, config, spec, (task,) if task else chosen,
                                    episodes, task))
    return list({job.key: job for job in jobs}.values())  # an env or seed named twice gives each job once


def result_path(out: str | os.PathLike, job: Job) -> Path:
    """Where ``job``'s evaluation is stored under ``out`` (its existence marks the job finished)."""
    return Path(out) / "jobs" / f"{job.name}.json"


def stale_results(out: str | os.PathLike, grid: Sequence[Job]) -> list[str]:
    """Result files in the place of a grid job (its domain, algorithm, seed and task) under another key: that job
    as it ran with other settings (a preset value changed since), which the report leaves out. Relative to
    ``<out>/jobs``."""
    paths = {result_path(out, job): job.key for job in grid}
    places: dict[Path, set[str]] = defaultdict(set)  # folder -> file names less their key
    for path, key in paths.items():
        places[path.parent].add(path.name[: -len(f"{key}.json")])
    stale = []
    for folder, prefixes in sorted(places.items()):
        for p in sorted(folder.glob("*.json")):
            place = re.fullmatch(rf"(.*)[0-9a-f]{{{KEY_LENGTH}}}\.json", p.name)
            if p not in paths and place and place.group(1) in prefixes:
                stale.append(str(p.relative_to(Path(out) / "jobs")))
    return stale


def store(output: JobOutput, out: str | os.PathLike, runs: str | os.PathLike, revision: dict[str, Any],
          dataset_digest: str | None = None) -> None:
    """Write a finished job: its files to ``<runs>/<name>/``, then (if it succeeded) its result json,
    the marker that it is done, with the digest of the dataset it trained on and the machine it ran on."""
    job = output.job
    with atomic_directory(Path(runs) / job.name, overwrite=True) as tmp:
        for name, content in output.files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_bytes(content)
    if output.error is None:
        write_json(result_path(out, job), {
            "key": job.key, "job": asdict(job), **revision, "dataset_digest": dataset_digest, "wall_s": output.wall_s,
            "machine": output.machine, "finished": datetime.datetime.now().isoformat(timespec="seconds"),
            "tasks": output.tasks})


def mixed_datasets(results: Sequence[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Domains whose finished jobs trained on more than one dataset: domain -> digest -> jobs
    (``unrecorded``: jobs that ran before digests were recorded)."""
    by_domain: dict[str, dict[str, int]] = {}
    for r in results:
        digests = by_domain.setdefault(domain_name(r["job"]["env_id"]), {})
        digest = r.get("dataset_digest") or "unrecorded"
        digests[digest] = digests.get(digest, 0) + 1
    return {domain: digests for domain, digests in by_domain.items() if len(digests) > 1}


def mixed_text(mixed: dict[str, dict[str, int]]) -> str:
    return "; ".join(f"{domain}: " + ", ".join(f"{d} ({n} jobs)" for d, n in sorted(digests.items()))
                     for domain, digests in mixed.items())


def gradient_steps(grid: Sequence[Job]) -> dict[str, dict[str, int]]:
    """``{env id: {algorithm: gradient steps}}`` of the trained algorithms (the random policy trains none)."""
    steps: dict[str, dict[str, int]] = {}
    for job in grid:
        if job.config.get("n_timesteps"):
            steps.setdefault(job.env_id, {})[job.algo] = int(job.config["n_timesteps"])
    return steps


def prepare_datasets(jobs: Sequence[Job], data: str | os.PathLike) -> dict[str, OfflineDataset]:
    """Collect (or load) each env's dataset once, before any job starts."""
    datasets = {}
    for job in jobs:
        if job.env_id not in datasets:
            preset = {"dataset": job.dataset}
            datasets[job.env_id] = pipeline.dataset_for(job.env_id, preset, dataset_folder(data, job.env_id,
                                                                                              job.dataset),
                                                          job.dataset["seed"])
    return datasets


def run_zero_shot(envs: Sequence[str], algos: Sequence[str], seeds: Sequence[int], preset: str = "cpu",
                  out: str | os.PathLike = DEFAULT_FOLDERS["out"], runs: str | os.PathLike = DEFAULT_FOLDERS["runs"],
                  data: str | os.PathLike = DEFAULT_FOLDERS["data"], overrides: dict[str, Any] | None = None,
                  tasks: Sequence[str] | None = None, episodes: int = 10, backend: str = "local", jobs: int = 1,
                  address: str | None = None, cpus_per_job: float = 1, gpus_per_job: float = 0,
                  device: str = "auto", reps: int = REPS, report_only: bool = False, allow_dirty: bool = False,
                  mixed_data: bool = False) -> dict[str, Any]:
    """Run the grid's unfinished jobs, then write ``<out>/zero_shot.{json,md,png}`` from all of its results.

    :param envs: env ids or domain names
    :param algos: names in :data:`~sb3_sc.experiments.algorithms.ALGORITHMS`, or swept variants of them
        (:func:`~sb3_sc.experiments.algorithms.algorithm`)
    :param out: results (per-job json and the report: small, meant to be committed)
    :param runs: per-job models and logs
    :param data: dataset folders, one per env and collection spec
    :param overrides: preset values (rl-zoo ``--hyperparams``) for all algorithms, ``<algo>.<key>`` for one
    :param backend: ``"local"`` (``jobs`` worker processes) or ``"ray"`` (``address``, resources per job)
    :param reps: bootstrap replications of the report's intervals
    :param report_only: run nothing, report what is finished
    :param allow_dirty: run jobs from a tree with uncommitted changes (refused otherwise: every job names the
        commit that ran it)
    :param mixed_data: aggregate jobs of one domain that trained on different datasets (by digest; refused
        otherwise), the report's header then says so
    :return: the report (as ``zero_shot.json``)
    :raises ValueError: a dirty tree or mixed datasets without their flag, before any job runs (mixed datasets:
        once the pending jobs' datasets are collected or loaded, so that their digests are known)
    """
    if backend not in backends.BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {backends.BACKENDS}")
    grid = make_jobs(envs, algos, seeds, preset, overrides, tasks, episodes)
    pending = [] if report_only else [job for job in grid if not result_path(out, job).exists()]
    failed: list[dict[str, str]] = []
    revision = git_revision()
    if pending and revision["dirty"] is None and not allow_dirty:
        raise ValueError("git cannot read the sb3_sc checkout (is git installed, and does it trust the folder's "
                         "owner?), so the jobs could not name the code that ran them: fix git or pass --allow-dirty")
    if pending and revision["dirty"] and not allow_dirty:
        raise ValueError(f"the sb3_sc tree ({revision['commit']}) has uncommitted changes: commit them (every job "
                         "records the commit that ran it) or pass --allow-dirty")
    if pending:
        datasets = prepare_datasets(pending, data)
        digests = {env_id: dataset.digest() for env_id, dataset in datasets.items()}
        to_come = [{"job": {"env_id": job.env_id}, "dataset_digest": digests[job.env_id]} for job in pending]
        _refuse_mixed(_finished(out, grid) + to_come, mixed_data)
        with tqdm(total=len(pending), desc=f"zero-shot jobs ({len(grid) - len(pending)} done before)",
                  unit="job") as bar:
            def on_done(output: JobOutput) -> None:
                store(output, out, runs, revision, digests[output.job.env_id])
                if output.error is not None:
                    failed.append({"job": output.job.name, "error": output.error.strip().splitlines()[-1],
                                   "traceback": str(Path(runs) / output.job.name / ERROR_FILE)})
                    bar.write(f"failed: {output.job.name}: {failed[-1]['error']} (see {failed[-1]['traceback']})")
                bar.set_postfix(failed=len(failed))
                bar.update(1)

            if backend == "ray":
                backends.run_ray(pending, datasets, on_done, address, cpus_per_job, gpus_per_job, device)
            else:
                backends.run_local(pending, datasets, on_done, jobs, device)
    results = _finished(out, grid)
    mixed = _refuse_mixed(results, mixed_data)
    settings = {"envs": [resolve_env_id(e, domains=True) for e in envs], "algos": list(algos), "seeds": list(seeds),
                "preset": preset,
                "overrides": overrides or {}, "tasks": list(tasks) if tasks else None, "episodes": episodes,
                "datasets": {job.env_id: job.dataset for job in grid},
                "gradient_steps": gradient_steps(grid),
                "oracle_policies": {job.env_id: job.config.get("policy", DEFAULT_ORACLE_POLICY) for job in grid
                                    if job.algo == "oracle"}, "reps": reps,
                "out": str(out), "runs": str(runs), "data": str(data),
                "jobs": {"total": len(grid), "finished": len(results), "stale": stale_results(out, grid)},
                "mixed_data": mixed_text(mixed)}
    return write_report(results, out, settings, failed)


def _finished(out: str | os.PathLike, grid: Sequence[Job]) -> list[dict[str, Any]]:
    """The stored results of the grid's finished jobs."""
    return [json.loads(p.read_text()) for p in (result_path(out, job) for job in grid) if p.exists()]


def _refuse_mixed(results: Sequence[dict[str, Any]], mixed_data: bool) -> dict[str, dict[str, int]]:
    """:func:`mixed_datasets` of ``results``; raises ValueError where there are some and ``mixed_data`` is False."""
    mixed = mixed_datasets(results)
    if mixed and not mixed_data:
        raise ValueError(f"jobs of one domain trained on different data ({mixed_text(mixed)}): rerun them on one "
                         "dataset, or pass --mixed-data to aggregate them anyway")
    return mixed


def check_reproduce(envs: Sequence[str], algos: Sequence[str], seeds: Sequence[int], n_jobs: int,
                    preset: str = "cpu", out: str | os.PathLike = DEFAULT_FOLDERS["out"],
                    data: str | os.PathLike = DEFAULT_FOLDERS["data"], overrides: dict[str, Any] | None = None,
                    tasks: Sequence[str] | None = None, episodes: int = 10, device: str = "auto") -> dict[str, Any]:
    """Rerun the first ``n_jobs`` finished jobs of the grid (in grid order) here, each with the torch threads it
    ran with (one where not recorded), and compare each episode's return with the stored one; writes
    ``<out>/reproduce.json``. On the machine and device that ran them, from the same commit and data, every
    difference is 0.

    :return: per job its largest absolute return difference, each task's mean return stored and rerun
        (``returns``), whether its dataset digest matches the stored one, and the largest difference overall
    :raises ValueError: no finished job to rerun
    """
    grid = make_jobs(envs, algos, seeds, preset, overrides, tasks, episodes)
    finished = [job for job in grid if result_path(out, job).exists()][:n_jobs]
    if not finished:
        raise ValueError(f"no finished job under {out} to rerun")
    datasets = prepare_datasets(finished, data)
    rows = []
    for job in tqdm(finished, desc="rerun finished jobs", unit="job"):
        stored = json.loads(result_path(out, job).read_text())
        output = execute(job, datasets[job.env_id], device, threads=(stored.get("machine") or {}).get("threads", 1))
        if output.error is not None:
            raise RuntimeError(f"{job.name} failed on its rerun: {output.error.strip().splitlines()[-1]}")
        assert output.tasks is not None  # no error: evaluated
        gaps = [float(np.max(np.abs(np.subtract(output.tasks[t]["returns"], stored["tasks"][t]["returns"]))))
                for t in job.tasks]
        rows.append({"job": job.name, "commit": stored.get("commit"), "max_abs_difference": max(gaps),
                     "returns": {t: {"stored": stored["tasks"][t]["return"], "rerun": output.tasks[t]["return"]}
                                 for t in job.tasks},
                     "dataset_matches": stored.get("dataset_digest") == datasets[job.env_id].digest()})
    report = {"revision": git_revision(), "jobs": rows,
              "max_abs_difference": max(r["max_abs_difference"] for r in rows)}
    write_json(Path(out) / "reproduce.json", report)
    return report
