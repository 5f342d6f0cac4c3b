"""The zero-shot grid's report: per-task returns, normalised scores, aggregates with intervals.

Two normalisations of a task's return: by the oracle's mean return on it (``"oracle"``, ExORL's
normaliser: SB3 TD3 trained offline on the true reward) and by the best zero-shot agent's mean
return on it (``"best"``, the paper's "percent of the best agent per task"; the references, which
are handed the task, are left out of that best). Intervals are 95% stratified bootstrap
intervals over seeds (:mod:`sb3_sc.experiments.scores`); an aggregate is over the tasks of a
group (a domain, the DMC domains together, everything) with the tasks as strata. An env that is not
sb3-sc's has one task, its own reward, reported as raw returns and success only: its rewards share no scale
with the others (``benchmarks/studies/foreign_envs.py`` scores the share of the oracle's gain over random).
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import sc_envs
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import machine_line
from sb3_sc.experiments.algorithms import algorithm
from sb3_sc.experiments.job import DEFAULT_FOLDERS, domain_name
from sb3_sc.experiments.plots import plot_report
from sb3_sc.experiments.provenance import revision_label
from sb3_sc.experiments.scores import (
    REPS,
    aggregate_iqm,
    aggregate_mean,
    probability_of_improvement,
    stratified_bootstrap,
)

NORMALISATIONS = {"oracle": "% oracle", "best": "% best"}
# Every SC/* reward is in [0, 1] per step: a reference return below one step of full reward (e.g. an
# oracle that never came near a maze goal, whose tolerance reward is then ~1e-30) normalises nothing.
MIN_NORMALISER = 1.0
COMPARE = ("sc", "sf-lap")  # the paper's claim: SC+Minpath above SF+Laplacian

Cell = tuple[str, str]  # (domain, task)
Index = dict[Cell, dict[str, dict[int, float]]]  # cell -> algo -> seed -> mean episode return


def rows(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (job, task): algorithm, env, task, seed, mean return, success, the commit it ran at."""
    out = []
    for r in results:
        job = r["job"]
        for task, t in r["tasks"].items():
            out.append({"algo": job["algo"], "env_id": job["env_id"], "domain": domain_name(job["env_id"]),
                        "task": task, "seed": job["seed"], "return": t["return"], "success": t["success"],
                        "commit": r["commit"], "dirty": r["dirty"], "key": r["key"],
                        "dataset_digest": r.get("dataset_digest"), "machine": r.get("machine")})
    return out


def _index(table: Sequence[dict[str, Any]], field: str = "return") -> Index:
    index: Index = defaultdict(dict)
    for row in table:
        if row[field] is not None:
            index[row["domain"], row["task"]].setdefault(row["algo"], {})[row["seed"]] = row[field]
    return index


def is_foreign(domain: str) -> bool:
    """An env that is not one of sb3-sc's domains: one task, its own reward, reported as raw returns."""
    return domain not in sc_envs.DOMAINS


def normalisers(index: Index) -> dict[Cell, dict[str, float | None]]:
    """Per task: the oracle's mean return and the best zero-shot agent's mean return (None: undefined, and on
    envs that are not sb3-sc's)."""
    out: dict[Cell, dict[str, float | None]] = {}
    for cell, by_algo in index.items():
        if is_foreign(cell[0]):
            out[cell] = {"oracle": None, "best": None}
            continue
        means = {a: float(np.mean(list(s.values()))) for a, s in by_algo.items()}
        zero_shot = [m for a, m in means.items() if not algorithm(a).reference]
        out[cell] = {"oracle": means.get("oracle"), "best": max(zero_shot) if zero_shot else None}
    return out


def matrix(index: Index, cells: Sequence[Cell], algo: str, norm: dict[Cell, dict[str, float | None]] | None = None,
           kind: str = "oracle") -> np.ndarray | None:
    """Scores (n_seeds, n_tasks) of ``algo`` on ``cells``, raw or divided by a normaliser ``kind``; one row per
    seed that ran any of the tasks, NaN where it has not run one (the bootstrap resamples each task's own runs).

    Tasks without runs, or whose normaliser is below :data:`MIN_NORMALISER`, are left out.
    """
    cols = []
    for cell in cells:
        runs = index.get(cell, {}).get(algo)
        scale = 1.0 if norm is None else norm[cell][kind]
        if runs and scale is not None and (norm is None or scale >= MIN_NORMALISER):
            cols.append({seed: value / scale for seed, value in runs.items()})
    seeds = sorted(set().union(*cols))
    return np.array([[c.get(s, np.nan) for c in cols] for s in seeds]) if seeds else None


def matrix_shape(scores: np.ndarray) -> dict[str, int]:
    """Tasks, seeds (the most any task has; ``min_seeds``: the fewest) and runs (finished (seed, task) pairs) of
    a :func:`matrix`."""
    per_task = np.isfinite(scores).sum(axis=0)
    return {"tasks": scores.shape[1], "seeds": int(per_task.max()), "runs": int(per_task.sum()),
            "min_seeds": int(per_task.min())}


def _estimate(statistic: Any, *scores: np.ndarray | None, reps: int) -> dict[str, float] | None:
    """The bootstrap estimate as a dict; None when some scores are undefined."""
    arrays = [s for s in scores if s is not None]
    return stratified_bootstrap(statistic, *arrays, reps=reps).as_dict() if len(arrays) == len(scores) else None


def _groups(domains: Sequence[str]) -> dict[str, list[str]]:
    groups = {d: [d] for d in domains}
    dmc = [d for d in domains if not is_foreign(d) and not _is_maze(d)]  # walker, cheetah, quadruped
    if len(dmc) > 1:
        groups["DMC"] = dmc
    if len(domains) > 1 and dmc != list(domains):
        groups["all"] = list(domains)
    return groups


def build_report(results: Sequence[dict[str, Any]], algos: Sequence[str], reps: int = REPS,
                 compare: tuple[str, str] = COMPARE) -> dict[str, Any]:
    """Tables of the grid's finished results (see the module doc).

    :param results: per-job result dicts (``<out>/jobs/**.json``)
    :param algos: column order
    :param compare: (X, Y): the probability that X beats Y, and the interval of their difference
    """
    table = rows(results)
    index, success = _index(table), _index(table, "success")
    norm = normalisers(index)
    foreign = sorted({d for d, _ in index if is_foreign(d)})
    domains = [d for d in sc_envs.DOMAINS if any(c[0] == d for c in index)] + foreign
    cells = {d: [c for c in index if c[0] == d] if d in foreign else
             [(d, t) for t in sc_envs.tasks(d) if (d, t) in index] for d in domains}
    tasks: dict[str, Any] = {}
    for d in domains:
        tasks[d] = {}
        for cell in cells[d]:
            entry: dict[str, Any] = {"normalisers": norm[cell]}
            tasks[d][cell[1]] = entry
            for algo in (a for a in algos if a in index[cell]):
                entry[algo] = {"seeds": sorted(index[cell][algo]),
                               "return": _estimate(aggregate_mean, matrix(index, [cell], algo), reps=reps),
                               "success": (float(np.mean(list(success[cell][algo].values())))
                                           if algo in success.get(cell, {}) else None)}
                for kind in NORMALISATIONS:
                    entry[algo][kind] = _estimate(aggregate_mean, matrix(index, [cell], algo, norm, kind), reps=reps)
    aggregates: dict[str, Any] = {}
    comparison: dict[str, Any] = {"x": compare[0], "y": compare[1], "groups": {}}
    primary = "oracle" if "oracle" in algos else "best"
    for group, members in _groups([d for d in domains if d not in foreign]).items():  # others: raw returns only
        group_cells = [c for d in members for c in cells[d]]
        aggregates[group] = {}
        for algo in algos:
            aggregates[group][algo] = by_kind = {}
            for kind in NORMALISATIONS:
                m = matrix(index, group_cells, algo, norm, kind)
                by_kind[kind] = None if m is None else {
                    **matrix_shape(m), "mean": _estimate(aggregate_mean, m, reps=reps),
                    "iqm": _estimate(aggregate_iqm, m, reps=reps)}
        if all(a in algos for a in compare):
            comparison["groups"][group] = _compare(index, group_cells, norm, compare, primary, reps)
    return {"normalisation": primary, "runs": table, "tasks": tasks, "aggregates": aggregates,
            "comparison": comparison}


def _compare(index: Index, cells: Sequence[Cell], norm: dict[Cell, dict[str, float | None]], pair: tuple[str, str],
             kind: str, reps: int) -> dict[str, Any] | None:
    """P(X > Y) over the tasks both ran, and the interval of the difference of their mean normalised scores
    (over those of the tasks that have a normaliser: ``normalised_tasks``)."""
    shared = [c for c in cells if all(a in index.get(c, {}) for a in pair)]
    x, y = (matrix(index, shared, a) for a in pair)
    sx, sy = (matrix(index, shared, a, norm, kind) for a in pair)  # the same normaliser: the same tasks kept
    if x is None or y is None or sx is None or sy is None:
        return None
    return {"tasks": x.shape[1], "normalised_tasks": sx.shape[1], "seeds": [x.shape[0], y.shape[0]],
            "runs": [matrix_shape(x)["runs"], matrix_shape(y)["runs"]],
            "probability_of_improvement": _estimate(probability_of_improvement, x, y, reps=reps),
            "difference": _estimate(lambda a, b: aggregate_mean(a) - aggregate_mean(b), sx, sy, reps=reps)}


# --- markdown --------------------------------------------------------------------------------


def _fmt(e: dict[str, float] | None, scale: float = 1.0, digits: int = 1, interval: bool = True) -> str:
    """An estimate as ``value [low, high]``; the value alone without ``interval`` (one seed: one draw, whose
    bootstrap interval would have zero width)."""
    if e is None:
        return ""
    v, lo, hi = (_number(scale * e[k], digits) for k in ("value", "low", "high"))
    return f"{v} [{lo}, {hi}]" if interval else v


def _number(x: float, digits: int) -> str:
    """``x`` to ``digits`` decimals, without the sign of a value that rounds to zero (no ``-0``)."""
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def command(settings: dict[str, Any]) -> str:
    """The ``sb3-sc`` command line that reruns (or resumes) the grid of ``settings``."""
    parts = ["sb3-sc experiment zero-shot", "--envs", *map(shlex.quote, settings["envs"]),
             "--algos", *map(shlex.quote, settings["algos"]), "--seeds", *map(str, settings["seeds"]),
             "--preset", shlex.quote(settings["preset"]), "--episodes", str(settings["episodes"])]
    if settings["tasks"]:
        parts += ["--tasks", *map(shlex.quote, settings["tasks"])]
    for flag in ("out", "runs", "data"):  # where the grid's files are, when not the defaults
        if settings.get(flag) and settings[flag] != DEFAULT_FOLDERS[flag]:
            parts += [f"--{flag}", shlex.quote(settings[flag])]
    if settings["reps"] != REPS:
        parts += ["--reps", str(settings["reps"])]
    if settings["overrides"]:  # values as JSON, which --hyperparams reads back as YAML
        parts += ["--hyperparams", *(shlex.quote(f"{k}:{v if isinstance(v, str) else json.dumps(v)}")
                                     for k, v in settings["overrides"].items())]
    if settings.get("mixed_data"):
        parts.append("--mixed-data")
    return " ".join(parts)


def _steps_text(by_algo: dict[str, int]) -> str:
    """One number when every algorithm of a domain trains as long, else each algorithm's."""
    if len(set(by_algo.values())) == 1:
        return f"{next(iter(by_algo.values())):,}"
    return ", ".join(f"{algo} {steps:,}" for algo, steps in by_algo.items())


def _jobs_per_label(runs: Sequence[dict[str, Any]], label: Callable[[dict[str, Any]], str], sep: str = ", ") -> str:
    """``label (N jobs)`` for each label of the runs, sorted; N counts distinct jobs (a job has a run per task)."""
    jobs: dict[str, set[str]] = defaultdict(set)
    for r in runs:
        jobs[label(r)].add(r["key"])
    return sep.join(f"{name} ({len(keys)} jobs)" for name, keys in sorted(jobs.items()))


def _digests_text(runs: Sequence[dict[str, Any]]) -> str:
    """Per domain, the datasets its jobs trained on (by digest) and how many jobs each; ``unrecorded``:
    jobs that ran before the digest was recorded."""
    def digest(r: dict[str, Any]) -> str:
        return f"`{r['dataset_digest']}`" if r.get("dataset_digest") else "unrecorded"
    domains = dict.fromkeys(r["domain"] for r in runs)
    return "; ".join(f"{domain}: {_jobs_per_label([r for r in runs if r['domain'] == domain], digest)}"
                     for domain in domains)


def _machines_text(runs: Sequence[dict[str, Any]]) -> str:
    """The machines the jobs ran on (one line each, :func:`~sb3_sc.common.machine.machine_line`) and how many
    jobs each; ``not recorded``: jobs that ran before the machine was recorded."""
    return _jobs_per_label(runs, lambda r: machine_line(r["machine"]) if r.get("machine") else "not recorded",
                           sep="; ")


def markdown(report: dict[str, Any], settings: dict[str, Any], figure: str | None = None) -> str:
    """The report as markdown: aggregates, the comparison, then per domain the per-task tables."""
    algos = settings["algos"]
    foreign = [d for d in report["tasks"] if is_foreign(d)]
    commits = sorted({revision_label(r) for r in report["runs"]})
    datasets = "; ".join(f"{domain_name(e)}: {s['steps']:,} `{s['policy']}` transitions"
                         for e, s in settings["datasets"].items())
    steps = "; ".join(f"{domain_name(e)}: {_steps_text(by_algo)}"
                      for e, by_algo in settings.get("gradient_steps", {}).items())
    oracles = "; ".join(f"{domain_name(e)}: `{p}`" for e, p in settings.get("oracle_policies", {}).items())
    mixed = settings.get("mixed_data")
    warning = [f"**Mixed data** (aggregated with --mixed-data): jobs of one domain trained on different datasets, "
               f"so their numbers do not compare as one experiment: {mixed}.", ""] if mixed else []
    stale = settings["jobs"].get("stale", [])
    if stale:
        warning += [f"**Stale results left out**: {len(stale)} result files under `jobs/` are of this grid's jobs as "
                    f"they ran with other settings (e.g. `{stale[0]}`); rerun those jobs, then delete the files.", ""]
    lines = ["# Zero-shot returns", "", *warning, f"`{command(settings)}`", "",
             f"{settings['jobs']['finished']} of {settings['jobs']['total']} jobs finished. "
             f"Episodes per task: {settings['episodes']}, from the standard start. Zero-shot agents infer each task "
             "from 10,000 relabelled transitions of the dataset" + _references_text(algos) + ". "
             "Datasets (one specification per domain, the same for every algorithm; the digests below say which "
             "collection each job trained on): " + datasets +
             (" (mazes: collected from starts anywhere in the free space; evaluation from the URLB start)"
              if any(_is_maze(domain_name(e)) for e in settings["datasets"]) else "") + ". "
             + (f"Gradient steps: {steps}. " if steps else "") + (f"The oracle's networks: {oracles}." if oracles
                                                                  else ""), "",
             f"Mean [95% stratified bootstrap interval] over seeds, {settings['reps']:,} replications, as rliable "
             "(the mean alone where each task has one seed); "
             "aggregates with the tasks of a group as strata (a task with fewer finished seeds than others resampled "
             "from its own: `12 x 1-3` says its tasks have 1 to 3), IQM = interquartile mean over runs x tasks. "
             "`% oracle`: return / the oracle's mean return on the task (ExORL); `% best`: return / the best "
             "zero-shot agent's mean return on the task (the paper's normalisation); blank where that reference "
             f"return is below {MIN_NORMALISER:g} (less than one step of full reward: nothing to normalise by).", "",
             *([f"Envs that are not sb3-sc's ({', '.join(foreign)}): one task, `own`, the env's own reward (a goal "
                "env: each episode's own goal), which the zero-shot agents infer from the rewards the dataset "
                "recorded (a goal env: from each episode's goal); raw returns and success only, at the env's `auto` "
                "preset.", ""] if foreign else []),
             f"Commits: {', '.join(commits) or 'none'}. Datasets by digest (`OfflineDataset.digest()`; one per "
             f"domain when every job trained on the same data): {_digests_text(report['runs']) or 'none'}. "
             f"Machines: {_machines_text(report['runs']) or 'none'} (other CPUs give other numbers for the same seed: "
             "torch picks its kernels by CPU).", ""]
    if report.get("failed"):
        lines += ["Failed jobs (retried by the next run):", ""]
        lines += [f"- `{f['job']}`: {f['error']} (`{f['traceback']}`)" for f in report["failed"]]
        lines.append("")
    lines += ["## Aggregates", "", "| group | algorithm | tasks x seeds | mean % oracle | IQM % oracle | mean % best | "
              "IQM % best |", "|---|---|---|---:|---:|---:|---:|"]
    for group, by_algo in report["aggregates"].items():
        for algo in algos:
            k = by_algo.get(algo) or {}
            sizes = {kind: _size_text(v) for kind, v in k.items() if v}
            size = (next(iter(sizes.values())) if len(set(sizes.values())) == 1
                    else "; ".join(f"{NORMALISATIONS[kind]} {text}" for kind, text in sizes.items()))
            if size:
                cells = [_fmt(k[kind][stat], 100, 0, k[kind]["seeds"] > 1) if k[kind] else "" for kind in NORMALISATIONS
                         for stat in ("mean", "iqm")]
                lines.append(f"| {group} | {algo} | {size} | " + " | ".join(cells) + " |")
    comp = report["comparison"]
    if comp["groups"]:
        x, y, kind = comp["x"], comp["y"], report["normalisation"]
        lines += ["", f"## {x} against {y}", "", f"| group | tasks | P({x} > {y}) | mean {NORMALISATIONS[kind]}: "
                  f"{x} - {y} |", "|---|---:|---:|---:|"]
        for group, c in comp["groups"].items():
            if c:
                tasks = c["tasks"] if c["normalised_tasks"] == c["tasks"] else \
                    f"{c['tasks']} ({c['normalised_tasks']} with a normaliser, in the difference)"
                several = min(c["seeds"]) > 1
                lines.append(f"| {group} | {tasks} | {_fmt(c['probability_of_improvement'], 1, 2, several)} | "
                             f"{_fmt(c['difference'], 100, 0, several)} |")
        lines += ["", "P(X > Y): per task, the probability that a run of X beats a run of Y (Mann-Whitney), averaged "
                  "over tasks (rliable's probability of improvement); an interval above 0.5, or a difference interval "
                  "above 0, says X is better on these tasks and seeds."]
    if figure:
        lines += ["", f"![zero-shot scores]({figure})"]
    for domain, by_task in report["tasks"].items():
        lines += ["", f"## {domain}"]
        lines += _task_table("Return", by_task, algos, lambda e: _fmt(e["return"], interval=len(e["seeds"]) > 1))
        if domain not in foreign:  # raw returns only: its reward shares no scale with the others
            lines += _task_table("% oracle", by_task, algos, lambda e: _fmt(e["oracle"], 100, 0, len(e["seeds"]) > 1))
            lines += _task_table("% best", by_task, algos, lambda e: _fmt(e["best"], 100, 0, len(e["seeds"]) > 1))
        if any(e.get(a, {}).get("success") is not None for e in by_task.values() for a in algos):
            lines += _task_table("Success (episodes within the goal's bound)", by_task, algos,
                                 lambda e: "" if e["success"] is None else f"{100 * e['success']:.0f}%")
    return "\n".join(lines) + "\n"


REFERENCES = {
    "oracle": "SB3 TD3 trained offline on the same data with the task's true reward (one per task; the preset's "
              "gradient steps, batch, learning rate and width unless the command overrides them)",
    "goal": "GoalTD3 handed the true goal state",
    "random": "uniform actions",
}


def _references_text(algos: Sequence[str]) -> str:
    """``; `oracle`: ...; `random`: ...`` for the references of the grid (:data:`REFERENCES`)."""
    return "".join(f"; `{name}`: {text}" for name, text in REFERENCES.items() if name in algos)


def _is_maze(domain: str) -> bool:
    return not is_foreign(domain) and sc_envs.geometry(domain) is not None


def _size_text(aggregate: dict[str, Any]) -> str:
    """``tasks x seeds``, with the fewest seeds a task has when some have run fewer (``12 x 1-3``)."""
    seeds = aggregate["seeds"]
    fewest = aggregate.get("min_seeds", seeds)
    return f"{aggregate['tasks']} x {seeds}" if fewest == seeds else f"{aggregate['tasks']} x {fewest}-{seeds}"


def _task_table(title: str, by_task: dict[str, Any], algos: Sequence[str], cell: Any) -> list[str]:
    shown = [a for a in algos if any(a in e for e in by_task.values())]
    lines = ["", f"### {title}", "", "| task | " + " | ".join(shown) + " |", "|---|" + "---:|" * len(shown)]
    for task, e in by_task.items():
        lines.append(f"| {task} | " + " | ".join(cell(e[a]) if a in e else "" for a in shown) + " |")
    return lines


def write_report(results: Sequence[dict[str, Any]], out: str | os.PathLike, settings: dict[str, Any],
                 failed: Sequence[dict[str, str]] = ()) -> dict[str, Any]:
    """Write ``<out>/zero_shot.json``, ``zero_shot.md`` and (with matplotlib) ``zero_shot.png``."""
    out = Path(out)
    report = {"settings": settings, **build_report(results, settings["algos"], settings["reps"]),
              "failed": list(failed)}
    figure = None
    if not all(is_foreign(d) for d in report["tasks"]):  # other envs: raw returns, nothing normalised to plot
        with contextlib.suppress(ImportError):  # matplotlib is in the `viz` extra
            figure = plot_report(report, out / "zero_shot.png").name
    write_json(out / "zero_shot.json", report)
    write_text(out / "zero_shot.md", markdown(report, settings, figure))
    return report
