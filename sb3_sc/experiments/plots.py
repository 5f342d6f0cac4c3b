"""Bar plots of the zero-shot report: per-task and aggregate normalised scores with their intervals."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

import sc_envs
from sb3_sc.viz.figures import pyplot, save_png


def _bars(ax: Any, labels: list[str], series: dict[str, list[dict[str, float] | None]]) -> None:
    """Grouped bars: one group per label, one bar per series, whiskers at the interval (missing: no bar)."""
    width = 0.8 / max(len(series), 1)
    for i, (name, estimates) in enumerate(series.items()):
        x = np.arange(len(labels)) + (i - (len(series) - 1) / 2) * width
        value = np.array([np.nan if e is None else 100 * e["value"] for e in estimates])
        err = np.array([[0.0, 0.0] if e is None else [100 * (e["value"] - e["low"]), 100 * (e["high"] - e["value"])]
                        for e in estimates]).T
        ax.bar(x, value, width, yerr=err, capsize=2, label=name)
    ax.set_xticks(np.arange(len(labels)), labels, rotation=60, ha="right", fontsize=7)
    ax.grid(axis="y", alpha=0.3)


def plot_report(report: dict[str, Any], path: str | os.PathLike) -> Path:
    """One row per sb3-sc domain (per-task scores), then the aggregates (mean per group), in the report's
    primary normalisation (% oracle when the oracle ran, else % best); other envs have no normalised scores."""
    plt = pyplot()
    kind, algos = report["normalisation"], report["settings"]["algos"]
    domains = [d for d in report["tasks"] if d in sc_envs.DOMAINS]
    fig, axes = plt.subplots(len(domains) + 1, 1, figsize=(12, 3.2 * (len(domains) + 1)), squeeze=False)
    for ax, domain in zip(axes[:-1, 0], domains):
        by_task = report["tasks"][domain]
        _bars(ax, list(by_task), {a: [(e.get(a) or {}).get(kind) for e in by_task.values()] for a in algos})
        ax.set_title(f"{domain}: per task", fontsize=9)
        ax.set_ylabel(f"% {kind}")
    groups = list(report["aggregates"])
    ax = axes[-1, 0]
    _bars(ax, groups, {a: [((report["aggregates"][g].get(a) or {}).get(kind) or {}).get("mean") for g in groups]
                       for a in algos})
    ax.set_title("mean over the tasks of each group (95% stratified bootstrap intervals over seeds)", fontsize=9)
    ax.set_ylabel(f"% {kind}")
    axes[0, 0].legend(fontsize=7, ncol=len(algos))
    fig.tight_layout()
    return save_png(fig, path)
