"""Zero-shot maze benchmark: SCTD3 (cpu preset) over seeds, its planning agent in every mode, and
the goal-conditioned references.

For each seed: train SCTD3 from the maze dataset (zero-shot: each task's w is inferred from 10k
relabelled transitions), and GoalTD3 for the same number of gradient steps (the reference: it is
handed the true goal state (x, y, 0, 0)). The planning agent (:class:`sb3_sc.HierarchicalSC`, its
default settings, chosen by ``planner_sweep.py`` on seed 0) runs in its ``switch`` and ``plan`` modes
(its ``sc`` mode is the plain SC policy); the SC model's own goal reacher, given the true goal, runs
straight to it and through the planner's graph. Everything acts from the standard URLB start.
Reports success on the 20 evaluation goals and on 20 goals drawn uniformly in the free space, the
return on the 4 reach tasks, and the planning agent's acting speed. Writes
``results/zero_shot_maze/zero_shot_maze.{json,md}`` (``--results``).

Run: ``python benchmarks/studies/zero_shot_maze.py --seeds 0 1 2`` (about 35 min per seed on 2 cores).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from maze_planning import (
    ENV,
    GOALS,
    REACH,
    acting_speed,
    free_goals,
    named_tasks,
    success_on_free_goals,
    success_with_true_goals,
)

import sc_envs
from sb3_sc import SCTD3, GoalTD3, HierarchicalSC, pipeline
from sb3_sc.common.io import write_json, write_text
from sb3_sc.evaluation import evaluate_zero_shot
from sb3_sc.zoo import goal_td3_kwargs, load_preset, parse_hyperparams, with_overrides
from sc_envs import point_mass_maze

RESULTS = Path(__file__).resolve().parents[2] / "results"
N_FREE_GOALS = 20


def true_goals(tasks: list[str]) -> dict[str, np.ndarray]:
    """The goal state (x, y, 0, 0) of each maze task, handed to the goal-conditioned reference."""
    return {t: np.array([*point_mass_maze.task_target(t), 0.0, 0.0], np.float32) for t in tasks}


def goal_diagnostics(sc: SCTD3, results: dict[str, dict[str, Any]], data_observations: np.ndarray) -> dict[str, Any]:
    """Why SC misses goals. Per goal: does the inferred task point at the goal's cluster (the cluster
    of the goal at rest is its largest entry), how large is the task's target cluster (90th-percentile
    distance of its dataset states to the goal, against the 0.03 success bound), and do the episodes
    enter that cluster. Failed episodes that entered it fault the cluster's size; those that never did
    fault the USFA and actor. The USFA's own account: its psi of the target cluster at the start (the
    discounted time it expects there) beside the Monte Carlo time the episodes spent there."""
    members = sc.cluster(data_observations)
    per_goal, failed_entered, failed = {}, 0, 0
    for task, goal in true_goals(GOALS).items():
        r = results[task]
        target = int(np.argmax(r["condition"]))
        own = np.linalg.norm(data_observations[members == target, :2] - goal[:2], axis=1)
        in_target = [sc.cluster(o) == target for o in r["observations"]]
        entered = [bool(hit.any()) for hit in in_target]
        starts = np.stack([o[0] for o in r["observations"]])
        predicted = sc.successor_clusters(starts, task=r["condition"])[:, target]
        achieved = [float((sc.gamma ** np.arange(len(hit) - 1) * hit[1:]).sum()) for hit in in_target]
        failed += sum(not hit for hit in r["reached"])
        failed_entered += sum(e and not hit for e, hit in zip(entered, r["reached"]))
        closest = [np.linalg.norm(o[:, :2] - goal[:2], axis=1).min() for o in r["observations"]]
        per_goal[task] = {"task_points_at_goal_cluster": target == int(sc.cluster(goal[None])[0]),
                          "target_cluster_radius": float(np.quantile(own, 0.9)) if len(own) else None,
                          "entered_target_cluster": float(np.mean(entered)), "success": r["success"],
                          "min_distance": float(np.mean(closest)),
                          "start_psi_target": float(predicted.mean()), "start_time_in_target": float(np.mean(achieved))}
    goals = per_goal.values()
    radii = [g["target_cluster_radius"] for g in goals if g["target_cluster_radius"] is not None]
    return {"tasks_pointing_at_goal_cluster": float(np.mean([g["task_points_at_goal_cluster"] for g in goals])),
            "median_target_cluster_radius": float(np.median(radii)),
            "failed_episodes_that_entered_target_cluster": failed_entered / failed if failed else None,
            **occupancy_account(list(goals)),
            "per_goal": per_goal}


def occupancy_account(goals: list[dict[str, Any]]) -> dict[str, float]:
    """Medians of the start psi of the target cluster and of the time the episodes spent there, over
    the goals reached at least once and over those never reached (nan: no such goal)."""
    out = {}
    for name, reached in (("reached", True), ("missed", False)):
        group = [g for g in goals if (g["success"] > 0) == reached]
        for key in ("start_psi_target", "start_time_in_target"):
            out[f"{name}_goals_{key}"] = float(np.median([g[key] for g in group])) if group else float("nan")
    return out


def planning_rows(sc: SCTD3, episodes: int, seed: int) -> dict[str, Any]:
    """The planning agent's switch and plan modes (plan also on goals drawn in the free space), and the
    SC model's goal reacher handed the true goal, straight and planned, on the 20 evaluation goals."""
    agent = HierarchicalSC(sc, seed=seed)
    rows: dict[str, Any] = {"cells": agent.cell_graph.n_nodes, "cell_edges": len(agent.cell_graph.sources),
                            "lookahead": agent.lookahead, "patience": agent.patience, "min_count": agent.min_count}
    for mode in ("switch", "plan"):
        agent.mode = mode
        rows[mode] = named_tasks(agent, episodes, seed)
    rows["plan"]["free_goal_success"] = float(np.mean(success_on_free_goals(agent, free_goals(N_FREE_GOALS, seed),
                                                                            episodes, seed)))
    rows["steps_per_second"] = acting_speed(agent)
    named_xy = np.array([point_mass_maze.task_target(t) for t in GOALS])
    for name, planner in (("reacher_straight", None), ("reacher_planned", agent)):
        per_goal = success_with_true_goals(sc, planner, named_xy, episodes, seed)
        rows[name] = {"goal_success": float(np.mean(per_goal)), "per_goal": dict(zip(GOALS, per_goal))}
    return rows


def planning_table(rows: dict[int, dict[str, Any]]) -> list[str]:
    """Markdown: per seed, goal success and reach return of every agent, and the planner's speed."""
    title = "## The planning agent (HierarchicalSC) and the goal reacher"
    if all(r.get("planning") is None for r in rows.values()):
        return ["", title, "", "Not run: the model has no goal reacher to drive the planning agent."]
    lines = ["", title, "",
             "Success on the 20 evaluation goals (the plan mode also on 20 goals drawn uniformly in the free space) "
             "and the mean return of the 4 reach tasks. `sc` is the plain SC policy (the table above); the goal "
             "reacher is the SC model's own, handed the true goal at rest: straight to it, or driven through the "
             "planner's graph.", "",
             "| seed | sc | switch | plan | plan, free-space goals | goal reacher straight | goal reacher planned | "
             "reach return sc / switch / plan | plan steps/s (1 env, 1 thread) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    columns: dict[str, list[float]] = {}
    for seed, r in rows.items():
        p = r.get("planning")
        if p is None:
            continue
        cells = {"sc": r["sc"]["goal_success"], "switch": p["switch"]["goal_success"],
                 "plan": p["plan"]["goal_success"], "plan free": p["plan"]["free_goal_success"],
                 "straight": p["reacher_straight"]["goal_success"], "planned": p["reacher_planned"]["goal_success"]}
        for name, value in cells.items():
            columns.setdefault(name, []).append(value)
        reach = " / ".join(f"{x:.0f}" for x in (r["sc"]["reach_return"], p["switch"]["reach_return"],
                                                p["plan"]["reach_return"]))
        lines.append(f"| {seed} | " + " | ".join(f"{100 * v:.0f}%" for v in cells.values())
                     + f" | {reach} | {p['steps_per_second']:.0f} |")
    if columns:
        lines.append("| mean | " + " | ".join(f"{100 * np.mean(v):.1f}%" for v in columns.values()) + " | | |")
    return lines


def public(results: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Results without the per-episode arrays (kept only for the diagnostics)."""
    drop = ("observations", "condition", "reached")
    return {task: {k: v for k, v in r.items() if k not in drop} for task, r in results.items()}


def summary(results: dict[str, dict[str, Any]]) -> dict[str, float]:
    return {"goal_success": float(np.mean([results[g]["success"] for g in GOALS])),
            "reach_return": float(np.mean([results[t]["return"] for t in REACH]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=None, help="gradient steps (default: the cpu preset's)")
    parser.add_argument("--goal-steps", type=int, default=None, help="GoalTD3 gradient steps (default: --steps)")
    parser.add_argument("--hyperparams", nargs="+", metavar="KEY:VALUE", default=[],
                        help="override cpu preset values (SCTD3's; GoalTD3 follows goal_reacher_kwargs)")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--runs", type=Path, default=Path("runs/zero_shot_maze"))
    parser.add_argument("--results", type=Path, default=RESULTS / "zero_shot_maze" / "zero_shot_maze",
                        help="where the summary goes: <results>.json and <results>.md")
    parser.add_argument("--no-goal-td3", action="store_true",
                        help="skip the stand-alone GoalTD3 reference (the SC model's own goal reacher stays)")
    parser.add_argument("--reuse", action="store_true",
                        help="reuse what is under --runs: a seed's results (seed<N>.json), else its trained models")
    args = parser.parse_args()
    overrides = parse_hyperparams(args.hyperparams)
    preset = with_overrides(load_preset(ENV, "cpu"), overrides)
    steps = args.steps or preset["n_timesteps"]
    goal_steps = args.goal_steps or steps
    settings = {"steps": steps, "goal_steps": goal_steps, "hyperparams": overrides}
    rows = {}
    for seed in args.seeds:
        seed_file = args.runs / f"seed{seed}.json"
        sc_path, goal_path = args.runs / f"sc_seed{seed}" / "model.zip", args.runs / f"goal_seed{seed}.zip"
        if args.reuse and seed_file.exists():
            rows[seed] = json.loads(seed_file.read_text())
            made_with = rows[seed].get("settings", settings)  # files from before settings were recorded
            if made_with != settings:
                raise SystemExit(f"{seed_file}: made with {made_with}, not {settings}; use another --runs folder")
            if "planning" not in rows[seed]:  # results from before the planning agent: add its rows
                data = pipeline.dataset_for(ENV, preset, Path("data") / f"maze_cpu_seed{seed}", seed)
                rows[seed]["planning"] = planning_rows(SCTD3.load(sc_path, dataset=data), args.episodes, seed)
                write_json(seed_file, rows[seed])
            continue
        data = pipeline.dataset_for(ENV, preset, Path("data") / f"maze_cpu_seed{seed}", seed)
        if args.reuse and sc_path.exists():
            sc = SCTD3.load(sc_path, dataset=data)
        else:
            sc = pipeline.train(ENV, data, sc_path.parent, steps=steps, seed=seed, **overrides)
        sc_results = evaluate_zero_shot(sc, ENV, GOALS + REACH, n_episodes=args.episodes, seed=seed,
                                        keep_observations=True)
        diagnostics = goal_diagnostics(sc, sc_results, data.observations[::10])
        goal_results = None
        if not args.no_goal_td3:
            if args.reuse and goal_path.exists():
                goal = GoalTD3.load(goal_path, dataset=data)
            else:
                goal = GoalTD3("MlpPolicy", gym.make(ENV), dataset=data, seed=seed, **goal_td3_kwargs(preset))
                goal.learn(goal_steps, progress_bar=True)
                goal.save(goal_path)
            goal_results = evaluate_zero_shot(goal, ENV, GOALS + REACH, n_episodes=args.episodes, seed=seed,
                                              conditions=true_goals(GOALS + REACH))
        rows[seed] = {"settings": settings, "sc": summary(sc_results),
                      "goal": None if goal_results is None else summary(goal_results),
                      "planning": planning_rows(sc, args.episodes, seed) if HierarchicalSC.supports(sc) else None,
                      "sc_diagnostics": diagnostics,
                      "sc_tasks": public(sc_results), "goal_tasks": goal_results}
        write_json(seed_file, rows[seed])
        print(seed, rows[seed]["sc"], rows[seed]["goal"])
    sc_success = np.mean([r["sc"]["goal_success"] for r in rows.values()])
    with_goal = [r for r in rows.values() if r["goal"] is not None]
    goal_success = np.mean([r["goal"]["goal_success"] for r in with_goal]) if with_goal else float("nan")
    command = (f"python benchmarks/studies/zero_shot_maze.py --seeds {' '.join(map(str, args.seeds))} "
               f"--episodes {args.episodes}")
    if args.no_goal_td3:
        command += " --no-goal-td3"
    if args.steps:
        command += f" --steps {steps}"
    if args.goal_steps:
        command += f" --goal-steps {goal_steps}"
    if args.hyperparams:
        command += " --hyperparams " + " ".join(f"'{h}'" for h in args.hyperparams)
    result = {"command": command, "steps": steps, "goal_steps": goal_steps, "hyperparams": overrides,
              "episodes": args.episodes, "seeds": rows,
              "sc_goal_success": float(sc_success), "goal_td3_goal_success": float(goal_success),
              "ratio": float(sc_success / goal_success) if goal_success > 0 else None,
              "domain": sc_envs.domain_of(ENV)}
    write_json(args.results.with_suffix(".json"), result)
    preset_name = "cpu preset" + (" with overrides" if overrides else "")
    lines = [f"# Zero-shot maze (SC/point_mass_maze-v0, {preset_name})", "",
             f"`{result['command']}`: {steps} SCTD3 and {goal_steps} GoalTD3 gradient steps, {args.episodes} episodes "
             "per task from the URLB start.",
             "", "| seed | SC goal success | GoalTD3 (true goal) success | SC reach return | GoalTD3 reach return | "
             "SC task points at the goal's cluster | target cluster radius (median) | failed SC episodes that entered "
             "the target cluster | missed goals: start psi of the target, predicted / Monte Carlo |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for seed, r in rows.items():
        d = r.get("sc_diagnostics")
        why = "| | | | " if d is None else (
            f"| {100 * d['tasks_pointing_at_goal_cluster']:.0f}% | {d['median_target_cluster_radius']:.3f} | "
            f"{100 * (d['failed_episodes_that_entered_target_cluster'] or 0):.0f}% | "
            f"{d.get('missed_goals_start_psi_target', float('nan')):.2f} / "
            f"{d.get('missed_goals_start_time_in_target', float('nan')):.2f} ")
        g = r["goal"]
        goal_cells = ("—", "—") if g is None else (f"{100 * g['goal_success']:.0f}%", f"{g['reach_return']:.1f}")
        lines.append(f"| {seed} | {100 * r['sc']['goal_success']:.0f}% | {goal_cells[0]} | "
                     f"{r['sc']['reach_return']:.1f} | {goal_cells[1]} " + why + "|")
    goal_mean = "—" if np.isnan(goal_success) else f"{100 * goal_success:.0f}%"
    lines += ["", f"Mean goal success: SC {100 * sc_success:.0f}%, GoalTD3 {goal_mean} over the "
              "seeds that ran it (—: not run, `--no-goal-td3`; target: SC >= 80% of GoalTD3). "
              "The success bound of a goal is 0.03; the target cluster is the "
              "task's largest entry, and a failed episode that never entered it was not carried there by the USFA "
              "and actor. psi of the target cluster at the start: the discounted time there that the USFA expects "
              f"(at most 1/(1 - gamma) = {1 / (1 - preset['gamma']):.0f}), beside the time the episodes spent there."]
    lines += planning_table(rows)
    write_text(args.results.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
