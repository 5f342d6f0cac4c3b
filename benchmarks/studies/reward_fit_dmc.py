"""How well each zero-shot agent's reward features express the DMC task rewards (held-out explained variance).

The zero-shot agents of the grid act on w inferred from reward samples: SC on the mean reward per cluster
(Eq. 10), SF on the least-squares w of its latent phi(s). Whatever the successor features then do, the policy
can only pursue the reward phi(s).w, so a feature set that cannot express a task's reward caps what the agent
can do on it. Per saved model of the grid's ``sc``, ``sc-lap``, ``sf-minpath`` and ``sf-lap`` jobs (cpu preset,
no overrides) and per task:

- w from the grid's own 10,000 reward samples (the evaluation's seed), exactly as the evaluation infers it
  (``model.infer_task(..., normalize=False)``: the scale of w does not change the policy, and the fit needs it);
- the explained variance corr(phi(s').w, r)^2 on 10,000 other dataset transitions (held out): the share of the
  reward's variation that the agent's reward phi(s).w follows (up to the offset and scale no policy depends on).

Two references per domain, fitted the same way: ``obs-kmeans``, one-hot K-Means cells of the standardised
observation with the SC models' number of clusters (a clustering that knows nothing of the dynamics), and
``obs-linear``, a linear fit of the raw observation plus a constant. The report also gives, for the clustered
models, how many clusters hold 90% of the dataset's states.

Writes ``results/reward_fit_dmc/reward_fit_dmc.{json,md}`` after each domain. Evaluation only: a few minutes per domain.

Run: ``python benchmarks/studies/reward_fit_dmc.py --envs walker cheetah quadruped --seeds 0 1 2``
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

import sc_envs
from sb3_sc.common.datasets import reward_sample_indices
from sb3_sc.common.io import write_json, write_text
from sb3_sc.experiments.grid import make_jobs, prepare_datasets
from sb3_sc.experiments.provenance import git_revision
from sb3_sc.experiments.reward_mse import assign, kmeans
from sb3_sc.sctd3 import SCTD3

RESULTS = Path(__file__).resolve().parents[2] / "results" / "reward_fit_dmc"
ALGOS = ("sc", "sc-lap", "sf-minpath", "sf-lap")
REFERENCES = ("obs-kmeans", "obs-linear")
N_SAMPLES = 10_000  # the grid's reward samples per task, and the held-out set's size
HELD_OUT_SEED = 10_000  # offset of the held-out draw's seed from the evaluation's


def explained_variance(predicted: np.ndarray, rewards: np.ndarray) -> float:
    """corr(predicted, r)^2: the share of the reward's variance that an affine map of ``predicted`` explains.

    Affine, because adding a constant to a reward, or scaling it, changes no optimal policy: what matters is
    whether phi(s).w rises and falls with r. (The plain R^2 would charge SF's latents, which have no constant
    feature, for the reward's mean.)
    """
    if predicted.std() == 0 or rewards.std() == 0:
        return 0.0
    return float(np.corrcoef(predicted, rewards)[0, 1] ** 2)


def model_fit(model: SCTD3, next_obs: np.ndarray, rewards: np.ndarray, fit: np.ndarray, held_out: np.ndarray) -> float:
    """Held-out explained variance of phi(s').w, w inferred from the ``fit`` rows (the grid's reward samples)."""
    w = model.infer_task(next_obs[fit], rewards[fit], normalize=False)
    return explained_variance(model.features(next_obs[held_out]) @ w, rewards[held_out])


def clusters_for_90_percent(model: SCTD3, observations: np.ndarray) -> int:
    """How many of the model's clusters hold 90% of ``observations`` (the most populated first)."""
    counts = np.sort(np.bincount(model.cluster(observations)))[::-1]
    return int(np.searchsorted(np.cumsum(counts), 0.9 * counts.sum()) + 1)


def reference_fits(next_obs: np.ndarray, rewards: dict[str, np.ndarray], fit: np.ndarray, held_out: np.ndarray,
                   n_clusters: int, seed: int) -> dict[str, dict[str, float]]:
    """Explained variance of the two observation references per task (fitted on the ``fit`` rows, scored on the
    ``held_out`` ones; one K-Means serves every task)."""
    fit_obs, test_obs = next_obs[fit], next_obs[held_out]
    mean, std = fit_obs.mean(0), fit_obs.std(0) + 1e-8
    centers = kmeans((fit_obs - mean) / std, n_clusters, seed=seed)
    fit_cells, test_cells = assign((fit_obs - mean) / std, centers), assign((test_obs - mean) / std, centers)
    counts = np.bincount(fit_cells, minlength=n_clusters)
    fit_design, test_design = (np.hstack([obs, np.ones((len(obs), 1))]) for obs in (fit_obs, test_obs))
    fits: dict[str, dict[str, float]] = {name: {} for name in REFERENCES}
    for task, r in rewards.items():
        fit_r, test_r = r[fit], r[held_out]
        sums = np.bincount(fit_cells, weights=fit_r, minlength=n_clusters)
        cell_means = np.where(counts > 0, sums / np.maximum(counts, 1), fit_r.mean())
        fits["obs-kmeans"][task] = explained_variance(cell_means[test_cells], test_r)
        w, *_ = np.linalg.lstsq(fit_design, fit_r, rcond=None)
        fits["obs-linear"][task] = explained_variance(test_design @ w, test_r)
    return fits


def domain_rows(env: str, seeds: list[int], runs: Path, data_root: Path) -> dict[str, Any]:
    """Per algorithm (and reference), per seed, per task: the held-out explained variance."""
    tasks = list(sc_envs.tasks(sc_envs.domain_of(env)))
    jobs = make_jobs([env], list(ALGOS), seeds)
    (data,) = prepare_datasets(jobs[:1], data_root).values()
    next_obs, rewards = data.next_observations, {task: data.relabel(task) for task in tasks}  # relabelled once

    def draws(seed: int) -> tuple[np.ndarray, np.ndarray]:  # the grid's reward samples, and the held-out set
        return (reward_sample_indices(len(data), N_SAMPLES, seed),
                reward_sample_indices(len(data), N_SAMPLES, seed + HELD_OUT_SEED))

    fits: dict[str, dict[int, dict[str, float]]] = {}
    used: dict[str, dict[int, int]] = {}
    n_clusters = None
    for job in jobs:
        path = runs / job.name / "model.zip"
        if not path.exists():
            print(f"skipped {job.name}: no saved model at {path}")
            continue
        model = SCTD3.load(path, dataset=data, device="cpu")
        fit, held_out = draws(job.seed)
        fits.setdefault(job.algo, {})[job.seed] = {task: model_fit(model, next_obs, r, fit, held_out)
                                                   for task, r in rewards.items()}
        if model.policy.clustered:
            n_clusters = model.features(next_obs[:1]).shape[-1]
            used.setdefault(job.algo, {})[job.seed] = clusters_for_90_percent(model, next_obs[held_out])
    for seed in seeds:
        for name, by_task in reference_fits(next_obs, rewards, *draws(seed), n_clusters or 50, seed).items():
            fits.setdefault(name, {})[seed] = by_task
    return {"env_id": env, "tasks": tasks, "n_clusters": n_clusters, "explained_variance": fits,
            "clusters_for_90": used}


def report(domains: dict[str, dict[str, Any]], command: str) -> str:
    """Markdown: per domain, the mean held-out explained variance over seeds per algorithm and task [min, max]."""
    lines = ["# How well the zero-shot agents' features express the DMC task rewards", "", f"`{command}`", "",
             "Held-out explained variance corr(phi(s').w, r)^2, w inferred as the grid's evaluation infers it (its "
             f"{N_SAMPLES:,} reward samples), scored on {N_SAMPLES:,} other dataset transitions; mean over seeds "
             "[min, max]. References: `obs-kmeans`, one-hot K-Means cells of the standardised observation (as many "
             "as SC's clusters); `obs-linear`, a linear fit of the observation plus a constant. 0: "
             "a reward unrelated to the task, 1: the task's reward up to offset and scale.", ""]
    for domain, result in domains.items():
        tasks, fits = result["tasks"], result["explained_variance"]
        lines += [f"## {domain}", "", "| features | seeds | " + " | ".join(tasks) + " |",
                  "|---|---:|" + "---:|" * len(tasks)]
        for name, by_seed in fits.items():
            cells = []
            for task in tasks:
                values = np.array([by_seed[seed][task] for seed in by_seed])
                cells.append(f"{values.mean():.2f} [{values.min():.2f}, {values.max():.2f}]")
            lines.append(f"| {name} | {len(by_seed)} | " + " | ".join(cells) + " |")
        for name, by_seed in result["clusters_for_90"].items():
            counts = ", ".join(f"seed {seed}: {n}" for seed, n in sorted(by_seed.items()))
            lines.append(f"\n{name}: {counts} of {result['n_clusters']} clusters hold 90% of the states.")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["walker", "cheetah", "quadruped"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--grid-runs", type=Path, default=Path("runs/zero_shot"), help="the grid's --runs")
    parser.add_argument("--grid-data", type=Path, default=Path("data/zero_shot"), help="the grid's --data")
    args = parser.parse_args()
    command = (f"python benchmarks/studies/reward_fit_dmc.py --envs {' '.join(args.envs)} "
               f"--seeds {' '.join(map(str, args.seeds))}")
    domains: dict[str, dict[str, Any]] = {}
    for env in args.envs:
        domains[sc_envs.domain_of(env)] = domain_rows(env, args.seeds, args.grid_runs, args.grid_data)
        write_json(RESULTS / "reward_fit_dmc.json", {"command": command, "commit": git_revision(), "domains": domains})
        write_text(RESULTS / "reward_fit_dmc.md", report(domains, command))
    print((RESULTS / "reward_fit_dmc.md").read_text())


if __name__ == "__main__":
    main()
