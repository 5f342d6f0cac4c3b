"""Does shortening psi's horizon lift the plain SC policy? The maze's 20 goals by pi(s; w) and by pi on waypoints.

``psi_horizon.py`` finds that psi tells the way to a goal 50-250 env steps from it at most states, and much less
often 350-450 steps out (the value of arriving sooner decays under the discount), and the maze's far room lies
390-480 steps from the start. If that is what stops the plain policy, handing it nearer targets should lift it.
This study hands it the clusters of its own plan: value iteration on the planning agent's cluster graph
(``sb3_sc.planning.cluster_mdp``) gives the route from the agent's cluster to the task's destination; the policy
acts by pi(s; w_k), w_k the one-hot task (centred, on the sphere) of the cluster ``--hops`` ahead on that route,
re-planned at every step, and by pi(s; w) itself once the destination is that close. The goal reacher plays no
part: every action is the USFA's. ``--hops 0`` is the plain policy.

At the end of each episode that missed its goal, the study also compares what psi promises in the cluster the
policy is asked to reach with the time the episode spent there (:func:`kept_promises`). Tasks are inferred as the
evaluation infers them (10,000 reward samples of each goal) and the episodes are the evaluation's
(``evaluate_zero_shot``, the URLB start). Writes ``results/psi_waypoints/<label>.json`` and the README
over every json there.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/psi_waypoints.py --model runs/maze_ckpt/seed1_40k.zip
--dataset data/zero_shot/point_mass_maze_ou_200000-70b0da60 --label seed1_40k`` (about 40 seconds per setting
and 10 episodes on one core).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch
from checkpoint_study import add_checkpoint_arguments, commands_and_machines, load_checkpoint, provenance, save_row
from psi_greedy import ENV, GOALS

from sb3_sc import SCTD3
from sb3_sc.common.io import write_text
from sb3_sc.common.tasks import normalize_task
from sb3_sc.evaluation import evaluate_zero_shot, infer_from_dataset
from sb3_sc.experiments.provenance import revision_label
from sb3_sc.planning import HierarchicalSC
from sb3_sc.planning.cluster_mdp import ClusterPlan, value_iteration

RESULTS = Path(__file__).resolve().parents[2] / "results" / "psi_waypoints"


class RouteWaypoints:
    """Acts on [obs, w] by pi(s; w_k), w_k the one-hot task of the cluster ``hops`` ahead on w's cluster route
    (``hops`` 0: by pi(s; w), asked to reach w's destination)."""

    def __init__(self, model: SCTD3, agent: HierarchicalSC, hops: int) -> None:
        self.model, self.graph, self.hops = model, agent.cluster_graph, hops
        self.plans: dict[bytes, ClusterPlan] = {}
        self.waypoint_tasks = normalize_task(torch.eye(model.task_dim), center=True).numpy()

    def plan(self, w: np.ndarray) -> ClusterPlan:
        """w's cluster plan, as the planning agent makes it."""
        key = w.tobytes()
        if key not in self.plans:
            self.plans[key] = value_iteration(self.graph, w, self.model.gamma)
        return self.plans[key]

    def asked(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per row of [obs, w]: the cluster the policy is asked to reach (the waypoint, or w's destination once it
        is that close) and the task it acts on."""
        dim = self.model.obs_dim
        tasks = observation[:, dim:].copy()
        clusters = np.zeros(len(observation), np.int64)
        for i, cluster in enumerate(self.model.cluster(observation[:, :dim])):
            route = self.plan(observation[i, dim:]).route(int(cluster))
            clusters[i] = route[-1]
            if 0 < self.hops < len(route) - 1:  # the destination is farther: head for the waypoint cluster
                clusters[i] = route[self.hops]
                tasks[i] = self.waypoint_tasks[clusters[i]]
        return clusters, tasks

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = observation[:, :self.model.obs_dim]
        return self.model.predict(np.concatenate([obs, self.asked(observation)[1]], 1), deterministic=True)[0], state


def kept_promises(model: SCTD3, policy: RouteWaypoints, w: np.ndarray, episodes: list[np.ndarray],
                  reached: list[bool], last: int = 100) -> list[tuple[float, float]]:
    """For each episode that missed its goal, at its final state: the discounted steps psi promises in the cluster
    the policy is asked to reach (psi(s, pi(s; w_k); w_k) of that cluster, out of 1/(1 - gamma)), against the
    same scale times the share of the episode's ``last`` steps spent there."""
    out = []
    horizon = 1.0 / (1.0 - model.gamma)
    for observations, hit in zip(episodes, reached, strict=True):
        if hit:
            continue
        final = np.concatenate([observations[-1:], w[None]], 1).astype(np.float32)
        cluster, task = policy.asked(final)
        promised = float(model.successor_clusters(final[:, :model.obs_dim], task=task)[0, cluster[0]])
        spent = float(np.mean(model.cluster(observations[-last:].astype(np.float32)) == cluster[0]))
        out.append((promised, horizon * spent))
    return out


def measure(model: SCTD3, hops: list[int], episodes: int, seed: int) -> dict[str, Any]:
    """Goal success per setting (0: the plain policy) and per goal."""
    agent = HierarchicalSC(model, mode="sc", seed=seed)
    tasks = {goal: infer_from_dataset(model, goal, seed=seed) for goal in GOALS}
    out: dict[str, Any] = {"gradient_steps": int(model._n_updates), "settings": {}}
    for k in hops:
        policy = RouteWaypoints(model, agent, k)  # k = 0: the waypoint is the destination, the task w itself
        results = evaluate_zero_shot(model if k == 0 else policy, ENV, list(GOALS), n_episodes=episodes, seed=seed,
                                     conditions=tasks, keep_observations=True)
        promises = [pair for goal, r in results.items()
                    for pair in kept_promises(model, policy, tasks[goal], r["observations"], r["reached"])]
        out["settings"][str(k)] = {"success": float(np.mean([r["success"] for r in results.values()])),
                                   "goals": {goal: r["success"] for goal, r in results.items()},
                                   "missed": len(promises),
                                   "promised": float(np.mean([p for p, _ in promises])) if promises else None,
                                   "kept": float(np.mean([q for _, q in promises])) if promises else None}
    return out


def report(rows: dict[str, dict[str, Any]]) -> str:
    hops = sorted({int(k) for row in rows.values() for k in row["settings"]})
    lines = ["# Does shortening psi's horizon lift the plain SC policy? (the maze's 20 goals)", "",
             "Goal success (share of goal x episode pairs) of pi(s; w_k), w_k the one-hot task of the cluster k hops "
             "ahead on the task's cluster route (value iteration, re-planned every step), pi(s; w) once the "
             "destination is that close; k = 0 is the plain SC policy (`benchmarks/studies/psi_waypoints.py` says "
             "why). Every action is the USFA's.", "",
             "| checkpoint | gradient steps | episodes per goal | " + " | ".join(
                 "plain pi(s; w)" if k == 0 else f"{k} hops ahead" for k in hops) + " | commit |",
             "|---|---:|---:|" + "---:|" * len(hops) + "---|"]
    for name, row in sorted(rows.items(), key=lambda item: (item[1]["gradient_steps"], item[0])):
        cells = [f"{100 * row['settings'][str(k)]['success']:.0f}%" if str(k) in row["settings"] else ""
                 for k in hops]
        lines.append(f"| {name} | {row['gradient_steps']:,} | {row['episodes']} | " + " | ".join(cells)
                     + f" | {revision_label(row['commit'])} |")
    lines += ["", "The promise that missed episodes end on: at the final state of each episode that missed its "
              "goal, the discounted steps (of 1/(1 - gamma)) psi(s, pi(s; w_k); w_k) expects in the cluster the "
              "policy is asked to reach (the waypoint, or the destination), against the same scale times the share "
              "of the episode's last 100 steps spent there.", "",
              "| checkpoint | k | missed episodes | psi promises | kept |", "|---|---:|---:|---:|---:|"]
    for name, row in sorted(rows.items(), key=lambda item: (item[1]["gradient_steps"], item[0])):
        for k, setting in sorted(row["settings"].items(), key=lambda item: int(item[0])):
            if setting.get("promised") is not None:
                lines.append(f"| {name} | {k} | {setting['missed']} | {setting['promised']:.1f} | "
                             f"{setting['kept']:.1f} |")
    lines += ["", "Per goal (goal_00 ... goal_19), success by setting:", ""]
    for name, row in sorted(rows.items(), key=lambda item: (item[1]["gradient_steps"], item[0])):
        for k, setting in sorted(row["settings"].items(), key=lambda item: int(item[0])):
            lines.append(f"- {name}, k = {k}: " + " ".join(f"{100 * s:.0f}" for s in setting["goals"].values()))
    return "\n".join(lines + commands_and_machines(rows)) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_checkpoint_arguments(parser)
    parser.add_argument("--hops", type=int, nargs="+", default=[0, 1, 2, 3], help="0: the plain policy")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per goal")
    args = parser.parse_args()
    if min(args.hops) < 0:
        parser.error("--hops must be 0 (the plain policy) or more")
    model = load_checkpoint(args)
    row = provenance("psi_waypoints.py", args, f"--hops {' '.join(map(str, args.hops))} --episodes {args.episodes}")
    row.update(episodes=args.episodes, **measure(model, args.hops, args.episodes, args.seed))
    text = report(save_row(RESULTS, row["checkpoint"], row))
    write_text(RESULTS / "README.md", text)
    print(text)


if __name__ == "__main__":
    main()
