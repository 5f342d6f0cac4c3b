"""Aggregate scores and stratified bootstrap intervals, as rliable (Agarwal et al., 2021) computes them.

rliable 1.2.0 needs ``arch<8``, which does not import with pandas 3, so the same estimators are
written here in numpy. They draw the same indices as rliable does from a seeded legacy
``RandomState`` (rliable draws from numpy's global one), so with ``np.random.seed(seed)`` before
rliable's call the intervals agree to the last digit (``tests/test_experiments.py``).

Scores are arrays of shape (n_runs, n_tasks): one row per seed, one column per task. A task may have fewer
runs than others (a grid still running): its missing runs are NaN. The bootstrap then resamples each task's
own runs (as many draws as it has runs), and every statistic here reads past the NaNs; on full arrays the
draws, and so the intervals, are rliable's exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Statistic = Callable[..., np.ndarray]

REPS = 50_000  # rliable's default number of bootstrap replications
CHUNK = 5_000  # replications resampled at once (bounds memory; the random stream is the same)


def aggregate_mean(scores: np.ndarray) -> np.ndarray:
    """Mean over tasks of the per-task mean over runs (rliable's ``aggregate_mean``).

    :param scores: (..., n_runs, n_tasks), NaN for a missing run
    :return: (...)
    """
    return np.nanmean(scores, axis=-2).mean(axis=-1)


def aggregate_iqm(scores: np.ndarray) -> np.ndarray:
    """Interquartile mean over all runs and tasks: the mean of the middle 50% (rliable's ``aggregate_iqm``,
    i.e. ``scipy.stats.trim_mean(scores, 0.25, axis=None)``).

    :param scores: (..., n_runs, n_tasks), NaN for a missing run
    :return: (...)
    """
    flat = np.sort(scores.reshape(*scores.shape[:-2], -1), axis=-1)  # NaNs sort last
    count = np.isfinite(flat).sum(axis=-1, keepdims=True)
    cut = (0.25 * count).astype(int)
    rank = np.arange(flat.shape[-1])
    middle = (rank >= cut) & (rank < count - cut)
    return np.where(middle, flat, 0.0).sum(axis=-1) / middle.sum(axis=-1)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y): per task, the Mann-Whitney U statistic of x's runs against y's over n_x n_y (ties count
    one half), averaged over tasks (rliable's ``probability_of_improvement``).

    :param x: (..., n_x, n_tasks) scores of algorithm X, NaN for a missing run
    :param y: (..., n_y, n_tasks) scores of algorithm Y, same tasks
    :return: (...)
    """
    diff = x[..., :, None, :] - y[..., None, :, :]  # (..., n_x, n_y, n_tasks)
    wins = np.where(np.isnan(diff), np.nan, (diff > 0) + 0.5 * (diff == 0))
    return np.nanmean(wins, axis=(-3, -2)).mean(axis=-1)


@dataclass(frozen=True)
class Estimate:
    """A point estimate and its bootstrap interval."""

    value: float
    low: float
    high: float

    def as_dict(self) -> dict[str, float]:
        return {"value": self.value, "low": self.low, "high": self.high}


def stratified_bootstrap(statistic: Statistic, *scores: np.ndarray, reps: int = REPS, size: float = 0.95,
                         seed: int = 0) -> Estimate:
    """Percentile interval of ``statistic(*scores)``, resampling runs with replacement within each task.

    With one score array this is rliable's ``StratifiedBootstrap``; with several (e.g. X and Y for
    the probability of improvement) each is resampled independently, as its
    ``StratifiedIndependentBootstrap``: per replication, the run indices of the first array, then of
    the second, ... .

    :param statistic: maps score arrays batched as (reps, n_runs, n_tasks) to (reps,)
    :param scores: each (n_runs_k, n_tasks), NaN for a missing run; the runs of one task are exchangeable, tasks
        are fixed (strata); every task needs a run
    :param reps: bootstrap replications
    :param size: coverage of the interval (0.95: the 2.5 and 97.5 percentiles)
    :param seed: seeds a legacy ``np.random.RandomState`` (rliable: ``np.random.seed(seed)``)
    """
    arrays = [np.asarray(s, dtype=float) for s in scores]
    if any(a.ndim != 2 or a.shape[0] == 0 for a in arrays) or len({a.shape[1] for a in arrays}) != 1:
        raise ValueError(f"scores must be (n_runs, n_tasks) arrays with runs and the same tasks, got "
                         f"{[a.shape for a in arrays]}")
    arrays, counts = zip(*(_runs_first(a) for a in arrays))
    rng = np.random.RandomState(seed)
    # one replication draws each array's (n_runs, n_tasks) run indices in turn, each below its task's run count
    highs = np.concatenate([np.broadcast_to(n, a.shape).ravel() for a, n in zip(arrays, counts)])
    splits = np.cumsum([a.size for a in arrays])[:-1]
    missing = [np.arange(a.shape[0])[:, None] >= n for a, n in zip(arrays, counts)]  # padding rows per task
    values = []
    for start in range(0, reps, CHUNK):
        n = min(CHUNK, reps - start)
        draws = np.split(rng.randint(0, np.broadcast_to(highs, (n, highs.size))), splits, axis=1)
        resampled = [np.where(pad, np.nan, np.take_along_axis(a[None], d.reshape(n, *a.shape), axis=1))
                     for a, d, pad in zip(arrays, draws, missing)]
        values.append(statistic(*resampled))
    alpha = 100 * (1 - size) / 2
    low, high = np.percentile(np.concatenate(values), [alpha, 100 - alpha])
    return Estimate(float(statistic(*[a[None] for a in arrays])[0]), float(low), float(high))


def _runs_first(scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each task's runs moved above its missing (NaN) ones, and each task's number of runs."""
    present = ~np.isnan(scores)
    counts = present.sum(axis=0)
    if not counts.all():
        raise ValueError(f"every task needs a run: tasks {np.flatnonzero(counts == 0).tolist()} have none")
    order = np.argsort(~present, axis=0, kind="stable")
    return np.take_along_axis(scores, order, axis=0), counts
