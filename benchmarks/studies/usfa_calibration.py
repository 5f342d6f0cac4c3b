"""Does the USFA know what its policy does? psi's predicted value against the discounted return it gets.

The zero-shot agents act greedily on Q(s, a; w) = psi(s, a; w).w, whose TD target (Eq. 7) bootstraps on
the actor's own actions: offline, nothing corrects a psi that promises more than the policy delivers outside
the data. Per saved model of the grid's ``sc`` and ``sf-lap`` jobs (cpu preset, no overrides) and per task,
with w inferred as the evaluation infers it, ``--episodes`` episodes from the env's reset; at every
``--stride``-th step t (the last ``--tail`` steps of an episode left out, so that the truncated sum is within
gamma^tail of the infinite one):

- ``predicted``: Q(s_t, pi(s_t; w); w), the value psi promises at the policy's own action;
- ``achieved``: sum_k gamma^k phi(s_{t+1+k}).w along the episode, the same reward actually collected
  (Monte Carlo, the agent's own reward, not the task's);
- ``corr``: their correlation over the starts (does psi's value rise and fall with what follows);
- for SC, ``gap`` = mean(predicted - achieved) / ((max_i w_i - min_i w_i) / (1 - gamma)): the overestimate as a
  fraction of the widest range that one-hot features allow (0: calibrated);
- for SC, ``occupancy_tv``: half the L1 distance between psi / (sum psi) and the discounted cluster visits
  that follow, normalised the same way (0: psi predicts the clusters the policy visits; 1: disjoint);
- the episode ``return`` of the task (the grid's number, fewer episodes);
- ``start_predicted`` and ``start_achieved``: the same two at the episode's first state; with ``--planning``,
  ``start_planned``: the discounted phi.w that the planning agent's episodes collect from that state, a better
  route's value for the same w. Below it, psi's own policy leaves value it could have (``start_achieved``
  near ``start_predicted``: psi knows; far above: it promises what nobody collects).

``--model PATH --dataset PATH`` measures one saved model (e.g. a learning curve's checkpoint) on ``--envs``' first
env instead of the grid's jobs.

Writes ``results/usfa_calibration/<--name>.{json,md}`` (default ``usfa_calibration``) after each model. Evaluation
only: about a minute per model.

Run: ``python benchmarks/studies/usfa_calibration.py --envs walker cheetah quadruped --seeds 0 1``
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

import sc_envs
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.evaluation import evaluate_zero_shot
from sb3_sc.experiments.grid import make_jobs, prepare_datasets
from sb3_sc.experiments.provenance import git_revision
from sb3_sc.planning import HierarchicalSC
from sb3_sc.sctd3 import SCTD3

RESULTS = Path(__file__).resolve().parents[2] / "results" / "usfa_calibration"
ALGOS = ("sc", "sf-lap")


def discounted_tail_sums(values: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = sum_{k >= 0} gamma^k values_{t+k} over the rest of the array, for every t (values (T, ...))."""
    sums = np.zeros_like(values, dtype=np.float64)
    running = np.zeros(values.shape[1:])
    for t in range(len(values) - 1, -1, -1):
        running = values[t] + gamma * running
        sums[t] = running
    return sums


def episode_calibration(model: SCTD3, observations: np.ndarray, w: np.ndarray, stride: int,
                        tail: int) -> dict[str, np.ndarray]:
    """Predicted and achieved values (and, for SC, the occupancy distance) at every ``stride``-th step."""
    gamma = float(model.gamma)
    features = model.features(observations[1:])  # phi(s_{t+1}) for t = 0 .. T-1
    achieved_occupancy = discounted_tail_sums(features, gamma)
    starts = np.arange(0, len(observations) - 1 - tail, stride)
    psi = model.successor_clusters(observations[starts], w)
    first = model.successor_clusters(observations[:1], w)  # the first state, even in an episode with no starts
    row = {"predicted": psi @ w, "achieved": achieved_occupancy[starts] @ w,
           "start_predicted": first @ w, "start_achieved": achieved_occupancy[:1] @ w}
    if model.policy.clustered:
        predicted_share = psi / psi.sum(-1, keepdims=True)
        achieved = achieved_occupancy[starts]
        row["occupancy_tv"] = 0.5 * np.abs(predicted_share - achieved / achieved.sum(-1, keepdims=True)).sum(-1)
    return row


def model_rows(model: SCTD3, env_id: str, tasks: list[str], episodes: int, seed: int, stride: int,
               tail: int, planning: HierarchicalSC | None = None) -> dict[str, dict[str, float]]:
    """Per task: mean predicted and achieved values, the normalised gap, SC's occupancy distance, the return;
    with ``planning``, the value its episodes collect from the first state (``start_planned``)."""
    results = evaluate_zero_shot(model, env_id, tasks, n_episodes=episodes, seed=seed, keep_observations=True)
    planned = {} if planning is None else evaluate_zero_shot(planning, env_id, tasks, n_episodes=episodes, seed=seed,
                                                             keep_observations=True)
    horizon = 1.0 / (1.0 - float(model.gamma))
    rows = {}
    for task, result in results.items():
        w = np.asarray(result["condition"])
        parts = [episode_calibration(model, obs, w, stride, tail) for obs in result["observations"]]
        merged = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        predicted, achieved = merged["predicted"], merged["achieved"]
        rows[task] = {"predicted": float(predicted.mean()), "achieved": float(achieved.mean()),
                      "corr": float(np.corrcoef(predicted, achieved)[0, 1]), "return": result["return"],
                      "start_predicted": float(merged["start_predicted"].mean()),
                      "start_achieved": float(merged["start_achieved"].mean()),
                      "gradient_steps": int(model._n_updates)}
        if task in planned:
            discounts = [float(model.gamma) ** np.arange(len(obs) - 1) for obs in planned[task]["observations"]]
            route = [discount @ (model.features(obs[1:]) @ w)  # sum_k gamma^k phi(s_{k+1}).w from the first state
                     for obs, discount in zip(planned[task]["observations"], discounts)]
            rows[task]["start_planned"] = float(np.mean(route))
        if "occupancy_tv" in merged:
            value_range = float(w.max() - w.min()) * horizon
            rows[task]["gap"] = float((predicted - achieved).mean()) / value_range
            rows[task]["occupancy_tv"] = float(merged["occupancy_tv"].mean())
    return rows


def report(rows: dict[str, dict[str, Any]], command: str) -> str:
    """Markdown: one row per model and task."""
    lines = ["# USFA calibration: the value psi promises against the discounted reward its policy collects", "",
             f"`{command}`", "",
             "Per model and task (w inferred as the grid's evaluation infers it; episodes from the env's reset): "
             "`predicted` Q(s_t, pi(s_t; w); w) = psi.w and `achieved` sum_k gamma^k phi(s_{t+1+k}).w along the "
             "episode (the agent's own reward), averaged over every stride-th step; `corr`: their correlation over "
             "those steps; SC only: `gap` = (predicted - achieved) / ((max w - min w) / (1 - gamma)), the "
             "overestimate as a share of the widest range of values; "
             "`occupancy TV` (SC): the total-variation distance between psi's cluster shares and the discounted "
             "cluster visits that follow.", "",
             "At the first state: `start predicted` and `start achieved`, the same two there; `start planned` "
             "(with `--planning`): the discounted phi.w the planning agent's episodes collect from it.", "",
             "`steps`: the model's gradient steps, as it saved them.", "",
             "| model | steps | task | return | predicted | achieved | corr | gap | occupancy TV | start predicted | "
             "start achieved | start planned |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, by_task in rows.items():
        for task, r in by_task.items():
            sc_only = f"{r['gap']:.3f} | {r['occupancy_tv']:.2f}" if "gap" in r else " | "
            start = [f"{r[k]:.2f}" if k in r else "" for k in ("start_predicted", "start_achieved", "start_planned")]
            lines.append(f"| {name} | {r['gradient_steps']} | {task} | {r['return']:.1f} | {r['predicted']:.2f} | "
                         f"{r['achieved']:.2f} | "
                         f"{r['corr']:.2f} | {sc_only} | " + " | ".join(start) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["walker", "cheetah", "quadruped"])
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--stride", type=int, default=25, help="steps between the measured starts")
    parser.add_argument("--tail", type=int, default=250, help="final steps of an episode not used as starts")
    parser.add_argument("--grid-runs", type=Path, default=Path("runs/zero_shot"), help="the grid's --runs")
    parser.add_argument("--grid-data", type=Path, default=Path("data/zero_shot"), help="the grid's --data")
    parser.add_argument("--name", default="usfa_calibration", help="results/usfa_calibration/<name>.{json,md}")
    parser.add_argument("--model", type=Path, help="one saved SCTD3 instead of the grid's jobs (needs --dataset)")
    parser.add_argument("--dataset", type=Path, help="the --model's dataset")
    parser.add_argument("--planning", action="store_true", help="also the planning agent's route (start_planned)")
    parser.add_argument("--tasks", nargs="+", help="these tasks only (default: all of the env's)")
    args = parser.parse_args()
    if (args.model is None) != (args.dataset is None):
        parser.error("--model and --dataset go together")
    if args.model is None and (args.planning or args.tasks):
        parser.error("--planning and --tasks measure one --model (the grid's jobs run every task, SC alone)")
    if args.model is not None and len(args.envs) > 1:
        parser.error("--model is measured on one env: give --envs that env alone")
    command = (f"python benchmarks/studies/usfa_calibration.py --name {args.name} --envs {' '.join(args.envs)} "
               + (f"--model {args.model} --dataset {args.dataset} " if args.model else
                  f"--algos {' '.join(args.algos)} --seeds {' '.join(map(str, args.seeds))} ")
               + f"--episodes {args.episodes}" + (" --planning" if args.planning else "")
               + (f" --tasks {' '.join(args.tasks)}" if args.tasks else ""))
    rows: dict[str, dict[str, Any]] = {}

    def save() -> None:  # after each model: a long grid keeps what it measured
        write_json(RESULTS / f"{args.name}.json", {"command": command, "commit": git_revision(), "rows": rows})
        write_text(RESULTS / f"{args.name}.md", report(rows, command))

    if args.model is not None:
        env_id = sc_envs.env_id(sc_envs.domain_of(args.envs[0]))
        model = SCTD3.load(args.model, dataset=OfflineDataset.load(args.dataset), device="cpu")
        planning = HierarchicalSC(model, seed=args.seeds[0]) if args.planning else None
        rows[str(args.model)] = model_rows(model, env_id, args.tasks or list(sc_envs.tasks(sc_envs.domain_of(env_id))),
                                           args.episodes, args.seeds[0], args.stride, args.tail, planning)
        save()
    else:
        for env in args.envs:
            env_id = sc_envs.env_id(sc_envs.domain_of(env))
            tasks = list(sc_envs.tasks(sc_envs.domain_of(env)))
            jobs = make_jobs([env_id], args.algos, args.seeds)
            (data,) = prepare_datasets(jobs[:1], args.grid_data).values()
            for job in jobs:
                path = args.grid_runs / job.name / "model.zip"
                if not path.exists():
                    print(f"skipped {job.name}: no saved model at {path}")
                    continue
                model = SCTD3.load(path, dataset=data, device="cpu")
                rows[job.name.rsplit("-", 1)[0]] = model_rows(model, env_id, tasks, args.episodes, job.seed,
                                                              args.stride, args.tail)
                save()
    print((RESULTS / f"{args.name}.md").read_text())


if __name__ == "__main__":
    main()
