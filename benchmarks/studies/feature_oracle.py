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
trained to ``--steps``, evaluated every ``--eval-every`` steps on the task's true reward as the oracle's jobs
are (10 episodes per task from the env's reset). The SC model itself is evaluated once, the same way.

Writes ``results/feature_oracle/<--label>.json`` at each evaluation point, and ``README.md`` over every json
beside the oracle's learning curve of the same seed (``results/learning_curves/<env>-oracle-seed<k>.json``,
when it has the step). A stopped run starts again from 0 (about 15 minutes per 10k steps for walker's four
tasks on one core).

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/feature_oracle.py --env walker --seed 0
--model runs/latent_dim/walker/sc@latent_dim=50/seed0-<key>/model.zip
--dataset data/zero_shot/walker_rnd_200000-23a1ae35 --label walker-sc20k-seed0 --steps 50000``
"""

from __future__ import annotations

import argparse
import datetime
import json
import shlex
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from learning_curves import RESULTS as CURVE_RESULTS
from learning_curves import machine
from tqdm.auto import tqdm

import sc_envs
from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.envs import resolve_env_id
from sb3_sc.common.io import write_json, write_text
from sb3_sc.evaluation import evaluate_zero_shot
from sb3_sc.experiments.algorithms import ALGORITHMS, fit_oracle, offline_td3
from sb3_sc.experiments.provenance import git_revision

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results" / "feature_oracle"
PRESET = "cpu"
EPISODES = 10
N_REWARD_SAMPLES = 10_000  # the evaluation's


def feature_rewards(model: SCTD3, task: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """SC's reward of ``task`` for every dataset transition, phi(s').w with w of Eq. (10) in the task's units, and
    that w."""
    w = model.infer_task(*reward_samples(model.dataset, task, N_REWARD_SAMPLES, seed), normalize=False)
    return (model.features(model.dataset.next_observations) @ w).astype(np.float32), w


def correlation(a: np.ndarray, b: np.ndarray) -> float | None:
    """Pearson's correlation of ``a`` and ``b``; None where either is constant (e.g. a sparse reward the data never
    collects)."""
    return None if a.std() == 0 or b.std() == 0 else float(np.corrcoef(a, b)[0, 1])


def true_returns(agent: Any, env_id: str, task: str, seed: int) -> dict[str, Any]:
    """``task``'s true return of a policy that acts on the plain observation (the oracle's evaluation)."""
    result = evaluate_zero_shot(agent, env_id, [task], n_episodes=EPISODES, seed=seed,
                                conditions={task: np.zeros(0, np.float32)})[task]
    return {"return": result["return"], "returns": result["returns"]}


def run(env_id: str, model_path: Path, dataset_path: Path, seed: int, steps: int, eval_every: int, label: str,
        logs: Path, tasks: list[str] | None = None) -> dict[str, Any]:
    """Train the feature oracle of each task (default: all of the env's) to ``steps``, writing ``<label>.json`` at
    each evaluation point."""
    data = OfflineDataset.load(dataset_path)
    model = SCTD3.load(model_path, dataset=data, device="cpu")
    if not model.policy.clustered:
        raise SystemExit(f"{model_path} has no clusters: the feature oracle is of SC's one-hot reward features")
    tasks = tasks or list(sc_envs.tasks(sc_envs.domain_of(env_id)))
    config = ALGORITHMS["oracle"].configure(env_id, PRESET, {})
    sc_results = evaluate_zero_shot(model, env_id, tasks, n_episodes=EPISODES, seed=seed)
    oracles, fits = {}, {}
    for task in tasks:
        rewards, w = feature_rewards(model, task, seed)
        fits[task] = {"w_min": float(w.min()), "w_max": float(w.max()),
                      "corr_with_task": correlation(rewards, data.relabel(task))}
        oracles[task] = offline_td3(gym.make(env_id, task=task), data, rewards, config, seed, logs / task, "cpu")
    revision = git_revision()
    record = {"label": label, "env_id": env_id, "seed": seed, "model": str(model_path),
              "model_steps": int(model._n_updates), "dataset": {"path": str(dataset_path), "digest": data.digest()},
              "config": {k: v for k, v in config.items() if k != "n_timesteps"}, "episodes": EPISODES,
              "commit": revision["commit"], "dirty": revision["dirty"], "machine": machine(),
              "reward_fit": fits, "sc": {t: {"return": r["return"], "returns": r["returns"]}
                                         for t, r in sc_results.items()}, "points": []}
    out = RESULTS / f"{label}.json"
    for step in tqdm(range(eval_every, steps + 1, eval_every), desc=label, unit="point"):
        for oracle in oracles.values():
            fit_oracle(oracle, step - int(oracle._n_updates))
        record["points"].append({"step": step, "finished": datetime.datetime.now().isoformat(timespec="seconds"),
                                 "feature_oracle": {t: true_returns(o, env_id, t, seed) for t, o in oracles.items()}})
        write_json(out, record)
    return record


def oracle_curve(env_id: str, seed: int) -> dict[int, dict[str, float]]:
    """step -> task -> return of the oracle's learning curve of ``seed`` (empty where there is none)."""
    path = CURVE_RESULTS / f"{sc_envs.domain_of(env_id)}-oracle-seed{seed}.json"
    if not path.exists():
        return {}
    points = json.loads(path.read_text())["points"]
    return {p["step"]: {t: r["return"] for t, r in p["agents"]["oracle"].items()} for p in points}


def row(task: str, corr: str, sc: float, cells: list[tuple[float, float | None]]) -> str:
    """A table row: the task, SC's return, then (feature oracle, oracle) per step (the oracle blank where its curve
    lacks the step)."""
    steps = " | ".join(f"{f:.0f} | {'' if o is None else f'{o:.0f}'}" for f, o in cells)
    return f"| {task} | {corr} | {sc:.0f} | {steps} |"


def report() -> str:
    """README.md: per run, per task, SC's return beside the feature oracle's and the oracle's at each step."""
    lines = ["# The oracle of SC's own reward: is the gap in the features or in the USFA?", "",
             "`benchmarks/studies/feature_oracle.py` (its docstring says what each column is). Per run: the SC model's "
             "return, then at each gradient step the feature oracle's (TD3 trained on SC's reward phi(s').w, "
             "evaluated on the task's true reward) and the oracle's (TD3 on the true reward: the learning curve of "
             "the same seed and data), 10 episodes per task. `corr` is the correlation of phi(s').w with the task's "
             "reward over the dataset.", ""]
    for path in sorted(RESULTS.glob("*.json")):
        record = json.loads(path.read_text())
        tasks, oracle = list(record["sc"]), oracle_curve(record["env_id"], record["seed"])
        steps = [p["step"] for p in record["points"]]
        lines += [f"## {record['label']}", "",
                  f"Model `{record['model']}` ({record['model_steps']:,} gradient steps, seed {record['seed']}); "
                  f"dataset {record['dataset']['digest']}; commit {record['commit']}; {record['machine']}.", "",
                  "| task | corr | SC | " + " | ".join(f"feature oracle {s // 1000}k | oracle {s // 1000}k"
                                                      for s in steps) + " |",
                  "|---|---:|---:|" + "---:|---:|" * len(steps)]
        for task in tasks:
            cells = [(p["feature_oracle"][task]["return"], oracle.get(p["step"], {}).get(task))
                     for p in record["points"]]
            corr = record["reward_fit"][task]["corr_with_task"]
            lines.append(row(task, "" if corr is None else f"{corr:.2f}", record["sc"][task]["return"], cells))
        means = [(float(np.mean([p["feature_oracle"][t]["return"] for t in tasks])),
                  float(np.mean([oracle[p["step"]][t] for t in tasks])) if p["step"] in oracle else None)
                 for p in record["points"]]
        lines.append(row("mean", "", float(np.mean([record["sc"][t]["return"] for t in tasks])), means))
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("run", help="train and evaluate one model's feature oracles")
    train.add_argument("--env", default="walker", help="an sb3-sc env id or domain (the model's)")
    train.add_argument("--model", type=Path, required=True, help="a saved SCTD3 (model.zip)")
    train.add_argument("--dataset", type=Path, required=True, help="the dataset folder it was trained on")
    train.add_argument("--seed", type=int, default=0, help="the oracle's seed and the evaluation's")
    train.add_argument("--steps", type=int, default=50_000, help="the feature oracle's gradient steps")
    train.add_argument("--eval-every", type=int, default=10_000)
    train.add_argument("--tasks", nargs="+", help="the env's tasks to measure (default: all)")
    train.add_argument("--label", required=True, help="the result's name (results/feature_oracle/<label>.json)")
    sub.add_parser("report", help="README.md from every result")
    args = parser.parse_args()
    if args.command == "run":
        if args.steps < args.eval_every or args.steps % args.eval_every:
            raise SystemExit(f"--steps {args.steps}: a multiple of --eval-every ({args.eval_every})")
        print("command:", shlex.join(["python", *sys.argv]))
        run(resolve_env_id(args.env, domains=True), args.model, args.dataset, args.seed, args.steps,
            args.eval_every, args.label, ROOT / "runs" / "feature_oracle" / args.label, args.tasks)
    write_text(RESULTS / "README.md", report())
    print((RESULTS / "README.md").read_text())


if __name__ == "__main__":
    main()
