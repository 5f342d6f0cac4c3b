"""Is SC's gap to the oracle in its reward features or in its successor features? The oracle of SC's reward.

Whatever psi and pi learn, an SC agent pursues the reward phi(s').w: its one-hot clusters weighted by the mean
reward per cluster (Eq. 10). The *feature oracle* is the grid's oracle (SB3 TD3, the same networks, data,
seed and gradient steps) trained on that reward instead of the task's, and evaluated on the task's true reward.
It is what an offline learner makes of SC's features, so it splits SC's gap to the oracle in two:

- ``oracle - feature oracle``: what the clusters lose (the part of the task's reward they cannot express, and
  the policy it steers towards);
- ``feature oracle - SC``: what the USFA loses (psi and pi of Eq. 7-8, given the same reward).

Per saved SC model (``--model``, its dataset ``--dataset``) and task: w inferred as the evaluation infers it
(10,000 reward samples at the seed), unnormalised (the task's units, which the oracle's hyperparameters are
tuned for; centring and scaling w change no policy); the dataset relabelled with phi(s').w; one TD3 per task
trained to ``--steps`` and evaluated every 10k steps on the task's true reward. It is the learning-curve driver's
oracle (``learning_curves.py``: the same networks, random streams, evaluation, checkpoints and resume) handed this
reward: at one seed and on one dataset, each task's TD3 at a step draws the minibatches of the grid's oracle job
of that task trained to it, and of the oracle's curve. The SC model itself is evaluated once, the same way (at its
own gradient steps).

``fit`` measures, without training, the explained variance of phi(s').w over the dataset for several saved
models of one dataset (e.g. the grid's model and a learning curve's checkpoint of the same seed), to see whether the
features express the task better with more gradient steps: ``results/feature_oracle/fit.json``.

Writes ``results/feature_oracle/<--label>.json`` at each evaluation point, and ``README.md`` over every run's json
beside the oracle's learning curve of the same seed (``results/learning_curves/<domain>-oracle-seed<k>.json``,
where it has the step and the same dataset digest). About 15 minutes per 10k steps for walker's four tasks on
one core.

``sf_minpath.py`` trains the same TD3 on the foreign suite's HalfCheetah (``td3_sc_reward``).

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/feature_oracle.py run --env walker --seed 0
--model runs/zero_shot/walker/sc/seed0-<key>/model.zip --dataset data/zero_shot/walker_rnd_200000-23a1ae35
--label walker-sc-seed0 --steps 50000``; ``python benchmarks/studies/feature_oracle.py fit --env walker --seed 0
--dataset <the same> --models <model.zip> <learning curve checkpoint sc.zip>``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import learning_curves as lc
import numpy as np
from reward_fit_dmc import explained_variance

import sc_envs
from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.datasets import RewardFn, reward_samples
from sb3_sc.common.envs import resolve_env_id
from sb3_sc.common.io import write_json, write_text
from sb3_sc.evaluation import evaluate_zero_shot

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results" / "feature_oracle"
FIT = RESULTS / "fit.json"
RUNS = ROOT / "runs" / "feature_oracle"  # checkpoints and the oracles' logs, outside git
EVAL_EVERY = 10_000  # the oracle's learning curve's
N_REWARD_SAMPLES = 10_000  # the evaluation's


def feature_rewards(model: SCTD3, task: str | RewardFn, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The reward ``model``'s features express for ``task`` (a name, or a reward function of next observations) at
    every transition of its dataset, phi(s').w, with w inferred from the evaluation's reward samples at ``seed``
    in the task's units (SC: Eq. 10; SF: least squares), and that w."""
    w = model.infer_task(*reward_samples(model.dataset, task, N_REWARD_SAMPLES, seed), normalize=False)
    return (model.features(model.dataset.next_observations) @ w).astype(np.float32), w


def run(env_id: str, model_path: Path, dataset_path: Path, seed: int, steps: int, label: str,
        allow_dirty: bool = False, tasks: tuple[str, ...] | None = None) -> Path:
    """Train the feature oracles of ``model_path`` to ``steps`` from where they stopped; ``<label>.json``.

    :param env_id: the sb3-sc env the model was trained on
    :param dataset_path: the dataset it was trained on
    :param seed: the oracles' and the evaluation's (pairs with the oracle's curve of that seed)
    :param steps: the oracles' gradient steps, a multiple of 10k
    :param tasks: default all of the env's
    """
    tasks = tasks or sc_envs.tasks(sc_envs.domain_of(env_id))
    curve = lc.Curve(env_id, "oracle", steps, EVAL_EVERY, tasks)
    if RESULTS / f"{label}.json" == FIT:
        raise SystemExit(f"--label {label}: {FIT.name} holds the fit command's records; name the run otherwise")
    revision, steps = lc.clean_revision(allow_dirty), lc.checked_stop(curve, steps, label)
    data = OfflineDataset.load(dataset_path)
    model = SCTD3.load(model_path, dataset=data, device="cpu")
    if not model.policy.clustered:
        raise SystemExit(f"{model_path} has no clusters: the feature oracle is of SC's one-hot reward features")
    rewards = {task: feature_rewards(model, task, seed)[0] for task in tasks}
    folder = RUNS / label
    trainer = lc.Trainer(curve, data, seed, folder / "checkpoint", folder / "logs", rewards=rewards)

    def fresh() -> dict[str, Any]:
        sc = evaluate_zero_shot(model, env_id, list(tasks), n_episodes=lc.EPISODES, seed=seed)
        return {"label": label, "env_id": env_id, "seed": seed, "model": str(model_path),
                "model_steps": int(model._n_updates), "dataset": {"path": str(dataset_path), "digest": trainer.digest},
                "config": {k: v for k, v in trainer.config.items() if k != "n_timesteps"}, "tasks": list(tasks),
                "episodes": lc.EPISODES, "sc": {t: {"return": r["return"], "returns": r["returns"]}
                                                for t, r in sc.items()},
                "explained_variance": {t: explained_variance(rewards[t], data.relabel(t)) for t in tasks},
                "points": []}

    return lc.train_run(trainer, RESULTS / f"{label}.json", fresh, steps, revision, label)


def fit(env_id: str, model_paths: list[Path], dataset_path: Path, seed: int) -> Path:
    """Add each model's explained variance of phi(s').w per task (w inferred at ``seed``) to ``fit.json``."""
    tasks = sc_envs.tasks(sc_envs.domain_of(env_id))
    data = OfflineDataset.load(dataset_path)
    records = json.loads(FIT.read_text()) if FIT.exists() else []
    for path in model_paths:
        model = SCTD3.load(path, dataset=data, device="cpu")
        fits = {t: explained_variance(feature_rewards(model, t, seed)[0], data.relabel(t)) for t in tasks}
        records = [r for r in records if not (r["model"] == str(path) and r["seed"] == seed)]
        records.append({"model": str(path), "env_id": env_id, "seed": seed, "model_steps": int(model._n_updates),
                        "dataset": data.digest(), "explained_variance": fits})
        print(f"{path}: {model._n_updates:,} steps, " + ", ".join(f"{t} {v:.3f}" for t, v in fits.items()))
    write_json(FIT, sorted(records, key=lambda r: (r["env_id"], r["dataset"], r["seed"], r["model_steps"])))
    return FIT


def fit_table() -> list[str]:
    """The README's section of ``fit.json``: explained variance per model, by gradient steps."""
    if not FIT.exists():
        return []
    records = json.loads(FIT.read_text())
    lines = ["## Explained variance against the model's gradient steps", "",
             "corr(phi(s').w, r)^2 over the dataset, per saved model (`feature_oracle.py fit`).", ""]
    for env_id in sorted({r["env_id"] for r in records}):
        tasks = sc_envs.tasks(sc_envs.domain_of(env_id))
        lines += [f"{env_id}:", "", "| model | seed | dataset | gradient steps | " + " | ".join(tasks) + " |",
                  "|---|---:|---|---:|" + "---:|" * len(tasks)]
        lines += [f"| `{r['model']}` | {r['seed']} | {r['dataset']} | {r['model_steps']:,} | "
                  + " | ".join(f"{r['explained_variance'][t]:.2f}" for t in tasks) + " |"
                  for r in records if r["env_id"] == env_id]
        lines.append("")
    return lines


def oracle_curve(env_id: str, seed: int, digest: str) -> dict[int, dict[str, float]]:
    """step -> task -> return of the oracle's learning curve of ``seed`` on the data of ``digest`` (empty where
    there is none)."""
    path = lc.RESULTS / f"{sc_envs.domain_of(env_id)}-oracle-seed{seed}.json"
    if not path.exists():
        return {}
    curve = json.loads(path.read_text())
    if curve["dataset"]["digest"] != digest:
        return {}
    return {p["step"]: {t: r["return"] for t, r in p["agents"]["oracle"].items()} for p in curve["points"]}


def mean_return(returns: dict[str, float], tasks: list[str]) -> float | None:
    """The mean of ``returns`` over ``tasks``; None when one of them is missing."""
    return float(np.mean([returns[t] for t in tasks])) if all(t in returns for t in tasks) else None


def row(name: str, fit: str, sc: float, cells: list[tuple[float, float | None]]) -> str:
    """A table row: the task's name, the explained variance of SC's reward, SC's return, then (feature oracle,
    oracle) per step (the oracle blank where its curve lacks the step)."""
    steps = " | ".join(f"{f:.0f} | {'' if o is None else f'{o:.0f}'}" for f, o in cells)
    return f"| {name} | {fit} | {sc:.0f} | {steps} |"


def report() -> str:
    """README.md: per run, per task, SC's return beside the feature oracle's and the oracle's at each step."""
    lines = ["# The oracle of SC's own reward: is the gap in the features or in the USFA?", "",
             "`benchmarks/studies/feature_oracle.py` (its docstring says what each column is). Per run: the "
             "explained variance of SC's reward phi(s').w (corr(phi(s').w, r)^2 over the dataset), the SC model's "
             "return at its own gradient steps, then at each gradient step the feature oracle's (TD3 trained on "
             "phi(s').w, evaluated on the task's true reward) and the oracle's (TD3 on the true reward: the learning "
             "curve of the same seed and data, blank where it has no such point), 10 episodes per task.", ""]
    for path in sorted(p for p in RESULTS.glob("*.json") if p != FIT):
        record = json.loads(path.read_text())
        tasks, points = record["tasks"], record["points"]
        oracle = oracle_curve(record["env_id"], record["seed"], record["dataset"]["digest"])

        commits = sorted({p["commit"][:10] for p in points if p["commit"]})
        lines += [f"## {record['label']}", "",
                  f"Model `{record['model']}` ({record['model_steps']:,} gradient steps), seed {record['seed']}, "
                  f"dataset {record['dataset']['digest']}; commits {', '.join(commits)}; "
                  f"{'; '.join(sorted({p['machine'] for p in points}))}.", "",
                  "| task | explained variance | SC | " + " | ".join(f"feature oracle {p['step'] // 1000}k | oracle "
                                                                     f"{p['step'] // 1000}k" for p in points) + " |",
                  "|---|---:|---:|" + "---:|---:|" * len(points)]
        for task in tasks:
            cells = [(p["agents"]["oracle"][task]["return"], oracle.get(p["step"], {}).get(task)) for p in points]
            lines.append(row(task, f"{record['explained_variance'][task]:.2f}", record["sc"][task]["return"], cells))
        means = [(float(np.mean([p["agents"]["oracle"][t]["return"] for t in tasks])),
                  mean_return(oracle.get(p["step"], {}), tasks)) for p in points]
        lines += [row("mean", "", float(np.mean([record["sc"][t]["return"] for t in tasks])), means), ""]
    return "\n".join(lines + fit_table())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("run", help="train and evaluate one model's feature oracles")
    train.add_argument("--env", default="walker", help="an sb3-sc env id or domain (the model's)")
    train.add_argument("--model", type=Path, required=True, help="a saved SCTD3 (model.zip)")
    train.add_argument("--dataset", type=Path, required=True, help="the dataset folder it was trained on")
    train.add_argument("--seed", type=int, default=0, help="the oracle's seed and the evaluation's")
    train.add_argument("--steps", type=int, default=50_000, help="the feature oracle's gradient steps")
    train.add_argument("--label", required=True, help="the result's name (results/feature_oracle/<label>.json)")
    train.add_argument("--allow-dirty", action="store_true", help="train from a tree with uncommitted changes")
    measure = sub.add_parser("fit", help="the explained variance of saved models' phi(s').w, without training")
    measure.add_argument("--env", default="walker", help="an sb3-sc env id or domain (the models')")
    measure.add_argument("--models", type=Path, nargs="+", required=True, help="saved SCTD3s of one dataset")
    measure.add_argument("--dataset", type=Path, required=True, help="the dataset folder they were trained on")
    measure.add_argument("--seed", type=int, default=0, help="the reward samples' seed (the evaluation's)")
    sub.add_parser("report", help="README.md from every result")
    args = parser.parse_args()
    if args.command == "run":
        run(resolve_env_id(args.env, domains=True), args.model, args.dataset, args.seed, args.steps, args.label,
            args.allow_dirty)
    elif args.command == "fit":
        fit(resolve_env_id(args.env, domains=True), args.models, args.dataset, args.seed)
    write_text(RESULTS / "README.md", report())
    print((RESULTS / "README.md").read_text())


if __name__ == "__main__":
    main()
