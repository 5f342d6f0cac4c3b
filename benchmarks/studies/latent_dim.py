"""Figure 7 of the paper: SC's return on walker's four tasks against the latent dimension n.

The runs are the zero-shot grid's, one variant of SC per n (``--sweep latent_dim:...``), at the cpu
preset otherwise (200k ``rnd`` transitions, 20k gradient steps), 3 seeds:

    sb3-sc experiment zero-shot --envs walker --algos sc --sweep latent_dim:25,100,200 \\
        --seeds 0 1 2 --out results/latent_dim --runs runs/latent_dim

n = 50 is the preset's own value, so its jobs are the zero-shot grid's plain ``sc`` jobs on walker (the same
job but for its name: seed 0's returns agree episode for episode), and the sweep need not train them again
(``--sweep latent_dim:25,100,200``). This script reads the grid's per-job files under ``results/latent_dim/jobs/``
and ``results/zero_shot/jobs/walker/sc/`` (the finished jobs so far; n is each job's ``latent_dim``; a job whose
settings other than n, or whose dataset, differ from the sweep's is left out and named) and draws the paper's
form: per task, the mean return over seeds of each n with its 95% percentile bootstrap interval over seeds, and
the mean over the four tasks (interval: seeds resampled within each task). Writes
``results/latent_dim/latent_dim.{json,md,png}`` (``--out``).

Run: ``python benchmarks/studies/latent_dim.py`` (seconds).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

import sc_envs
from sb3_sc.common.io import write_json, write_text
from sb3_sc.experiments.algorithms import SWEEP_SEPARATOR
from sb3_sc.experiments.provenance import revision_label
from sb3_sc.experiments.scores import aggregate_mean, stratified_bootstrap

KEY = "latent_dim"
ENV_ID = "SC/walker-v0"
PAPER = ("n = 25 hurts, n = 200 too; the best returns are at intermediate n, between 50 and 100 (Section 5, "
         "Figure 7; 1M gradient steps on 5M ExORL transitions)")


def latent_dim_of(algo: str) -> int | None:
    """The n of a swept SC variant's name (``sc@latent_dim=25`` -> 25); None for any other algorithm."""
    base, _, setting = algo.partition(SWEEP_SEPARATOR)
    key, _, value = setting.partition("=")
    return int(value) if base == "sc" and key == KEY else None


def is_walker_sc(record: dict[str, Any]) -> bool:
    """Whether a grid job is SC on walker, plain or a variant of its latent dimension."""
    algo = record["job"]["algo"]
    return record["job"]["env_id"] == ENV_ID and (algo == "sc" or latent_dim_of(algo) is not None)


def settings(record: dict[str, Any]) -> dict[str, Any]:
    """A job's settings but its name, seed and n, with its dataset's digest: what every point of the figure
    shares (flattened: ``config.gamma``, ``dataset``, ...)."""
    job = {k: v for k, v in record["job"].items() if k not in ("algo", "seed", "config")}
    config = {f"config.{k}": v for k, v in record["job"]["config"].items() if k != KEY}
    return {**job, **config, "dataset": record.get("dataset_digest")}


def reference_settings(records: list[dict[str, Any]]) -> dict[str, Any]:
    """The settings most of the swept variants' jobs share (the figure's), those of any job when none is swept."""
    swept = [r for r in records if r["job"]["algo"] != "sc"] or records
    counts = Counter(json.dumps(settings(r), sort_keys=True) for r in swept)
    return json.loads(counts.most_common(1)[0][0]) if counts else {}


def left_out_because(record: dict[str, Any], reference: dict[str, Any]) -> str | None:
    """Why a job is no point of the figure (no recorded dataset, no n, settings other than ``reference``, named);
    None for a point."""
    mine = settings(record)
    if mine["dataset"] is None:
        return "no dataset digest recorded"
    if KEY not in record["job"]["config"]:
        return f"no {KEY} in its config"
    differ = sorted(k for k in {*mine, *reference} if mine.get(k) != reference.get(k))
    return f"other {', '.join(differ)} than the figure's" if differ else None


Returns = dict[int, dict[int, dict[str, float]]]


def load_returns(*folders: Path) -> tuple[Returns, list[str], list[str]]:
    """n -> seed -> task -> mean return from the grid's per-job files of walker SC under ``folders``; the commits
    that ran them; and the jobs left out, each with why: no recorded dataset or latent dimension, or settings
    other than the figure's (:func:`reference_settings`), named.

    :raises ValueError: two jobs of one n and seed that returned differently
    """
    found = [(path, json.loads(path.read_text())) for folder in folders for path in sorted(folder.glob("**/*.json"))]
    records = [(path, r) for path, r in found if is_walker_sc(r)]
    reference = reference_settings([r for _, r in records])
    returns: Returns = {}
    commits, left_out = set(), []
    for path, record in records:
        why = left_out_because(record, reference)
        if why:
            left_out.append(f"{path} ({why})")
            continue
        n, seed = record["job"]["config"][KEY], record["job"]["seed"]
        tasks = {t: r["return"] for t, r in record["tasks"].items()}
        if seed in returns.get(n, {}):
            if returns[n][seed] != tasks:
                raise ValueError(f"{path}: a second job of n = {n}, seed {seed} that returned otherwise "
                                 f"(keep one result per job under {', '.join(map(str, folders))})")
            continue  # the same job under two names (n = 50: the grid's sc and the sweep's)
        returns.setdefault(n, {})[seed] = tasks
        commits.add(revision_label(record))
    return returns, sorted(commits), left_out


def summarize(returns: Returns, tasks: list[str], seed: int = 0) -> dict[str, Any]:
    """Per n: per task and over the tasks, the mean over seeds and its bootstrap interval (``seed``: the
    bootstrap's)."""
    out: dict[str, Any] = {}
    for n in sorted(returns):
        scores = np.array([[returns[n][job_seed].get(t, np.nan) for t in tasks] for job_seed in sorted(returns[n])])
        out[str(n)] = {"seeds": sorted(returns[n]),
                       "tasks": {t: stratified_bootstrap(aggregate_mean, scores[:, [i]], seed=seed).as_dict()
                                 for i, t in enumerate(tasks)},
                       "mean": stratified_bootstrap(aggregate_mean, scores, seed=seed).as_dict()}
    return out


def plot(summary: dict[str, Any], tasks: list[str], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [*tasks, "mean"]
    dims = list(summary)
    fig, ax = plt.subplots(figsize=(8, 3.6))
    width = 0.8 / max(len(dims), 1)
    for k, n in enumerate(dims):
        cells = [summary[n]["tasks"][t] for t in tasks] + [summary[n]["mean"]]
        x = np.arange(len(groups)) + (k - (len(dims) - 1) / 2) * width
        value = np.array([c["value"] for c in cells])
        n_seeds = len(summary[n]["seeds"])
        err = np.array([[c["value"] - c["low"] for c in cells], [c["high"] - c["value"] for c in cells]])
        ax.bar(x, value, width, yerr=err if n_seeds > 1 else None, capsize=2,  # one seed: no interval to draw
               label=f"n = {n} ({n_seeds} seed{'s' if n_seeds > 1 else ''})")
    ax.set_xticks(np.arange(len(groups)), groups)
    ax.set_ylabel("return (mean over seeds, 95% interval)")
    ax.set_title("SC on walker against the latent dimension n (paper Fig. 7)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)


def report(summary: dict[str, Any], tasks: list[str], commits: list[str], left_out: list[str], png: str) -> str:
    def cell(c: dict[str, float], n_seeds: int) -> str:
        return f"{c['value']:.0f} [{c['low']:.0f}, {c['high']:.0f}]" if n_seeds > 1 else f"{c['value']:.0f}"

    lines = ["# SC's latent dimension on walker (paper Fig. 7)", "",
             "`python benchmarks/studies/latent_dim.py`, from the jobs of `sb3-sc experiment zero-shot --envs walker "
             "--algos sc --sweep latent_dim:25,100,200 --seeds 0 1 2 --out results/latent_dim --runs "
             "runs/latent_dim` (cpu preset: 200k `rnd` transitions, 20k gradient steps, 10 episodes per task) and, "
             "for n = 50 (the preset's), the zero-shot grid's walker `sc` jobs.", "",
             "| n | seeds | " + " | ".join(tasks) + " | mean over tasks |",
             "|---|---|" + "---|" * (len(tasks) + 1)]
    for n, row in summary.items():
        lines.append(f"| {n} | {', '.join(map(str, row['seeds']))} | "
                     + " | ".join(cell(row["tasks"][t], len(row["seeds"])) for t in tasks)
                     + f" | {cell(row['mean'], len(row['seeds']))} |")
    lines += ["", "Mean return over seeds [95% percentile bootstrap interval over seeds; for the mean over tasks, "
              "seeds resampled within each task; none for one seed].", "", f"The paper: {PAPER}.", "",
              f"Commits: {', '.join(commits) or 'none'}.", "",
              *([f"Left out: {'; '.join(left_out)}.", ""] if left_out else []), f"![SC return against n]({png})", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--jobs", type=Path, default=Path("results/latent_dim/jobs"),
                        help="the sweep's per-job files (the grid's --out, jobs/)")
    parser.add_argument("--base-jobs", type=Path, default=Path("results/zero_shot/jobs/walker/sc"),
                        help="the zero-shot grid's walker sc jobs: n = 50, the preset's")
    parser.add_argument("--out", type=Path, default=Path("results/latent_dim/latent_dim"),
                        help="writes <out>.json, <out>.md, <out>.png")
    parser.add_argument("--seed", type=int, default=0, help="seeds the bootstrap")
    args = parser.parse_args()
    returns, commits, left_out = load_returns(args.jobs, args.base_jobs)
    if not returns:
        raise SystemExit(f"{args.jobs}, {args.base_jobs}: no finished walker SC job to draw "
                         f"(sc{SWEEP_SEPARATOR}{KEY}=N or sc)")
    tasks = list(sc_envs.tasks("walker"))
    summary = summarize(returns, tasks, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out.with_suffix(".json"), {"summary": summary, "tasks": tasks, "commits": commits,
                                               "left_out": left_out, "paper": PAPER})
    png = args.out.with_suffix(".png")
    plot(summary, tasks, png)
    write_text(args.out.with_suffix(".md"), report(summary, tasks, commits, left_out, png.name))
    print(args.out.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
