"""Figure 7 of the paper: SC's return on walker's four tasks against the latent dimension n.

The runs are the zero-shot grid's, one variant of SC per n (``--sweep latent_dim:...``), at the cpu
preset otherwise (200k ``rnd`` transitions, 20k gradient steps), 3 seeds:

    sb3-sc experiment zero-shot --envs walker --algos sc --sweep latent_dim:25,50,100,200 \\
        --seeds 0 1 2 --out results/latent_dim --runs runs/latent_dim

This script reads the grid's per-job files under ``results/latent_dim/jobs/`` (the finished jobs so
far) and draws the paper's form: per task, the mean return over seeds of each n with its 95%
percentile bootstrap interval over seeds, and the mean over the four tasks (interval: seeds resampled
within each task). Writes ``results/latent_dim/latent_dim.{json,md,png}`` (``--out``).

Run: ``python benchmarks/studies/latent_dim.py`` (seconds).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

import sc_envs
from sb3_sc.common.io import write_json, write_text
from sb3_sc.experiments.algorithms import SWEEP_SEPARATOR
from sb3_sc.experiments.provenance import revision_label
from sb3_sc.experiments.scores import aggregate_mean, stratified_bootstrap

KEY = "latent_dim"
PAPER = ("n = 25 hurts, n = 200 too; the best returns are at intermediate n, between 50 and 100 (Section 5, "
         "Figure 7; 1M gradient steps on 5M ExORL transitions)")


def latent_dim_of(algo: str) -> int | None:
    """The n of a swept SC variant's name (``sc@latent_dim=25`` -> 25); None for any other algorithm."""
    base, _, setting = algo.partition(SWEEP_SEPARATOR)
    key, _, value = setting.partition("=")
    return int(value) if base == "sc" and key == KEY else None


def load_returns(jobs: Path) -> tuple[dict[int, dict[int, dict[str, float]]], list[str]]:
    """n -> seed -> task -> mean return, from the grid's per-job files; and the commits that ran them."""
    returns: dict[int, dict[int, dict[str, float]]] = {}
    commits = set()
    for path in sorted(jobs.glob("**/*.json")):
        record = json.loads(path.read_text())
        n = latent_dim_of(record["job"]["algo"])
        if n is None:
            continue
        seed = record["job"]["seed"]
        if seed in returns.get(n, {}):
            raise ValueError(f"{path}: a second job of n = {n}, seed {seed} (keep one result per job in {jobs})")
        returns.setdefault(n, {})[seed] = {t: r["return"] for t, r in record["tasks"].items()}
        commits.add(revision_label(record))
    return returns, sorted(commits)


def summarize(returns: dict[int, dict[int, dict[str, float]]], tasks: list[str], seed: int = 0) -> dict[str, Any]:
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


def report(summary: dict[str, Any], tasks: list[str], commits: list[str], png: str) -> str:
    def cell(c: dict[str, float], n_seeds: int) -> str:
        return f"{c['value']:.0f} [{c['low']:.0f}, {c['high']:.0f}]" if n_seeds > 1 else f"{c['value']:.0f}"

    lines = ["# SC's latent dimension on walker (paper Fig. 7)", "",
             "`python benchmarks/studies/latent_dim.py`, from the jobs of `sb3-sc experiment zero-shot --envs walker "
             "--algos sc --sweep latent_dim:25,50,100,200 --seeds 0 1 2 --out results/latent_dim --runs "
             "runs/latent_dim` (cpu preset: 200k `rnd` transitions, 20k gradient steps, 10 episodes per task).", "",
             "| n | seeds | " + " | ".join(tasks) + " | mean over tasks |",
             "|---|---|" + "---|" * (len(tasks) + 1)]
    for n, row in summary.items():
        lines.append(f"| {n} | {', '.join(map(str, row['seeds']))} | "
                     + " | ".join(cell(row["tasks"][t], len(row["seeds"])) for t in tasks)
                     + f" | {cell(row['mean'], len(row['seeds']))} |")
    lines += ["", "Mean return over seeds [95% percentile bootstrap interval over seeds; for the mean over tasks, "
              "seeds resampled within each task; none for one seed].", "", f"The paper: {PAPER}.", "",
              f"Commits: {', '.join(commits) or 'none'}.", "", f"![SC return against n]({png})", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--jobs", type=Path, default=Path("results/latent_dim/jobs"),
                        help="the sweep's per-job files (the grid's --out, jobs/)")
    parser.add_argument("--out", type=Path, default=Path("results/latent_dim/latent_dim"),
                        help="writes <out>.json, <out>.md, <out>.png")
    parser.add_argument("--seed", type=int, default=0, help="seeds the bootstrap")
    args = parser.parse_args()
    returns, commits = load_returns(args.jobs)
    if not returns:
        raise SystemExit(f"{args.jobs}: no finished job of a swept SC variant (sc{SWEEP_SEPARATOR}{KEY}=N)")
    tasks = list(sc_envs.tasks("walker"))
    summary = summarize(returns, tasks, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out.with_suffix(".json"), {"summary": summary, "tasks": tasks, "commits": commits,
                                               "paper": PAPER})
    png = args.out.with_suffix(".png")
    plot(summary, tasks, png)
    write_text(args.out.with_suffix(".md"), report(summary, tasks, commits, png.name))
    print(args.out.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
