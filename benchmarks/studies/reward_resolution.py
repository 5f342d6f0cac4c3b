"""Where a foreign env's reward is lost: in SC's latent, or in its partition into clusters?

Question: on the rows of the foreign-env suite that SC misses (HalfCheetah run, Reacher; its README), does the
minpath latent varphi(s) not carry the reward, or do its clusters cut it too coarsely? Per row and seed, on the
suite's saved model (``foreign_envs.py run``; nothing is trained here), the held-out R^2 of the row's reward of
next states (its reward function, or the env's reward as the dataset recorded it; ``reacher_distance``: Reacher's
distance part alone) predicted by:

- ``model clusters``: the model's own clusters, each its mean reward (Eq. 10): what SC acts on;
- ``K-Means K``: K-Means of the latent at more clusters (``--clusters``; 20 Lloyd steps from K random states),
  each cluster its mean reward;
- ``10-NN latent``: the mean reward of the 10 nearest fitting states in the latent, which any fine enough
  partition of the latent approaches;
- ``10-NN obs``: the same in the raw observations.

Fit on ``--samples`` random transitions, scored on a quarter as many others. A reward that depends on the
action (Reacher's control cost) is beyond every column: they all see states only.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/reward_resolution.py --seeds 0`` (minutes per row). Writes
``results/reward_resolution/`` (README.md, json and png).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from foreign_envs import ROOT, ROWS, run_folder
from scipy.cluster.vq import kmeans2

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.io import atomic_path, write_json, write_text
from sb3_sc.common.machine import describe_machine
from sb3_sc.common.tasks import cluster_mean_task
from sb3_sc.experiments.provenance import git_revision, revision_label

RESULTS = ROOT / "results" / "reward_resolution"
NEIGHBOURS = 10


def reacher_distance(next_obs: np.ndarray) -> np.ndarray:
    """Reacher's distance part, -||fingertip - target|| (observations 8-9): its reward without the action's cost."""
    return -np.linalg.norm(next_obs[:, 8:10], axis=1)


# task -> (the suite row whose model and data it reads, its reward: None for the row's own); HalfCheetah run
# backward is forward's reward negated, so its R^2 is forward's
TASKS: dict[str, tuple[str, Callable[[np.ndarray], np.ndarray] | None]] = {
    "mountaincar": ("mountaincar", None),
    "mountaincar_ou": ("mountaincar_ou", None),
    "reacher": ("reacher", None),
    "reacher_distance": ("reacher", reacher_distance),
    "halfcheetah_forward": ("halfcheetah_forward", None),
}


def r2(predicted: np.ndarray, target: np.ndarray) -> float:
    """1 - mean squared error / variance of ``target``."""
    return float(1.0 - np.mean((target - predicted) ** 2) / np.var(target))


def cluster_means(fit_labels: np.ndarray, test_labels: np.ndarray, fit_y: np.ndarray, k: int) -> np.ndarray:
    """Eq. (10) per label on the fitting set (:func:`~sb3_sc.common.tasks.cluster_mean_task`), read at the test
    labels."""
    counts = torch.as_tensor(np.bincount(fit_labels, minlength=k))
    sums = torch.as_tensor(np.bincount(fit_labels, weights=fit_y, minlength=k))
    return cluster_mean_task(counts, sums).numpy()[test_labels]


def nearest_mean(fit_x: np.ndarray, test_x: np.ndarray, fit_y: np.ndarray, chunk: int = 1_024) -> np.ndarray:
    """Mean of ``fit_y`` over each test point's :data:`NEIGHBOURS` nearest fitting points (Euclidean)."""
    fit_t, y = torch.as_tensor(fit_x, dtype=torch.float32), torch.as_tensor(fit_y)
    out = []
    for start in range(0, len(test_x), chunk):
        gaps = torch.cdist(torch.as_tensor(test_x[start:start + chunk], dtype=torch.float32), fit_t)
        out.append(y[gaps.topk(NEIGHBOURS, largest=False).indices].mean(-1))
    return torch.cat(out).numpy()


def measure(model: SCTD3, data: OfflineDataset, reward: Any, samples: int, clusters: list[int],
            seed: int) -> dict[str, Any]:
    """The R^2 of each predictor (see the module docstring) on one model's data."""
    rng = np.random.default_rng(seed)
    picked = rng.choice(len(data), size=min(len(data), samples + samples // 4), replace=False)
    fit, test = picked[:samples], picked[samples:]
    states, y = data.next_observations, data.relabel(reward).astype(np.float64)
    latent_fit, latent_test = model.latent(states[fit]), model.latent(states[test])
    own = int(model.task_dim)

    def own_clusters(latent: np.ndarray) -> np.ndarray:  # model.cluster(states), from the latent already encoded
        with torch.no_grad():
            return model.policy.clusterer.predict(torch.as_tensor(latent, device=model.device)).cpu().numpy()

    scores = {"model clusters": r2(cluster_means(own_clusters(latent_fit), own_clusters(latent_test), y[fit], own),
                                   y[test])}
    for k in clusters:
        centres, labels = kmeans2(latent_fit.astype(np.float64), k, iter=20, minit="points", seed=seed)
        test_labels = torch.cdist(torch.as_tensor(latent_test, dtype=torch.float32),
                                  torch.as_tensor(centres, dtype=torch.float32)).argmin(-1).numpy()
        scores[f"K-Means {k}"] = r2(cluster_means(labels, test_labels, y[fit], k), y[test])
    scores[f"{NEIGHBOURS}-NN latent"] = r2(nearest_mean(latent_fit, latent_test, y[fit]), y[test])
    scores[f"{NEIGHBOURS}-NN obs"] = r2(nearest_mean(states[fit], states[test], y[fit]), y[test])
    return {"clusters": own, "latent_dim": int(latent_fit.shape[1]), "fit": len(fit), "test": len(test),
            "r2": scores}


def report(results: dict[str, dict[str, Any]], command: str, revision: dict[str, Any]) -> str:
    """README.md: the question, the command, the table, the figure, the commit and the machine."""
    columns = list(next(iter(results.values()))["r2"])
    lines = ["# Where a foreign env's reward is lost: SC's latent or its clusters", "",
             "Question: on the foreign-env suite's rows that SC misses, does the minpath latent not carry the "
             "reward, or do its clusters cut it too coarsely (`benchmarks/studies/reward_resolution.py`, its "
             "docstring says how each column predicts)? Held-out R^2 of the row's reward of next states, on the "
             "suite's saved models.", "", f"`{command}`", "",
             "| task | seed | clusters | " + " | ".join(columns) + " |",
             "|---|---:|---:|" + "---:|" * len(columns)]
    for key, r in results.items():
        name, seed = key.rsplit("-seed", 1)
        lines.append(f"| {name} | {seed} | {r['clusters']} | " + " | ".join(f"{r['r2'][c]:.2f}" for c in columns)
                     + " |")
    first = next(iter(results.values()))
    lines += ["", f"Fitting and scoring states per task: {first['fit']:,} and {first['test']:,}. `reacher` and the "
              "MountainCar rows score the env's own reward, with its control cost of the action, which no state-only "
              "column can express; `reacher_distance` is Reacher's distance part alone.", "",
              "![R^2 per predictor](reward_resolution.png)", "",
              f"Commit: {revision_label(revision)}. "
              f"Machine: {describe_machine()['cpu']}.", ""]
    return "\n".join(lines)


def plot(results: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    columns = list(next(iter(results.values()))["r2"])
    fig, ax = plt.subplots(figsize=(8, 3.5))
    width = 0.8 / len(columns)
    for j, column in enumerate(columns):
        ax.bar(np.arange(len(results)) + j * width, [r["r2"][column] for r in results.values()], width, label=column)
    ax.set_xticks(np.arange(len(results)) + 0.4 - width / 2, [key.replace("-seed", "\nseed ") for key in results],
                  fontsize=8)
    ax.set_ylabel("held-out R^2 of the reward")
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(fontsize=7, ncols=len(columns), loc="upper center", bbox_to_anchor=(0.5, 1.13), frameon=False)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--samples", type=int, default=40_000, help="fitting transitions per row")
    parser.add_argument("--clusters", type=int, nargs="+", default=[400, 1600], help="K-Means sizes of the latent")
    parser.add_argument("--runs", type=Path, help="the suite's run folders (default: foreign_envs.py's)")
    args = parser.parse_args()
    command = (f"python benchmarks/studies/reward_resolution.py --tasks {' '.join(args.tasks)} --seeds "
               f"{' '.join(map(str, args.seeds))} --samples {args.samples} --clusters "
               f"{' '.join(map(str, args.clusters))}")
    revision, results = git_revision(), {}
    for name in args.tasks:
        row, reward = ROWS[TASKS[name][0]], TASKS[name][1]
        for seed in args.seeds:
            folder = run_folder(row, seed, tiny=False)
            if args.runs is not None:
                folder = args.runs / folder.name
            if not (folder / "model.zip").is_file():
                print(f"skipped {name} seed {seed}: no suite model at {folder / 'model.zip'}")
                continue
            data = OfflineDataset.load(folder / "dataset")
            model = SCTD3.load(folder / "model.zip", dataset=data, device="cpu")
            results[f"{name}-seed{seed}"] = measure(model, data, reward or row.reward, args.samples, args.clusters,
                                                    seed)
            print(name, seed, {k: round(v, 3) for k, v in results[f"{name}-seed{seed}"]["r2"].items()}, flush=True)
    if not results:
        raise SystemExit("no suite model found: run foreign_envs.py run first (or pass --runs)")
    write_json(RESULTS / "reward_resolution.json", {"command": command, "commit": revision, "results": results})
    plot(results, RESULTS / "reward_resolution.png")
    write_text(RESULTS / "README.md", report(results, command, revision))
    print((RESULTS / "README.md").read_text())


if __name__ == "__main__":
    main()
