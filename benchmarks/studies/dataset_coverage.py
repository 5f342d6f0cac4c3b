"""What RND exploration buys over random and OU play at the same dataset size, and what RND costs.

Coverage, per domain, of the ``rnd``, ``random`` and ``ou`` datasets of ``--steps`` transitions:

- maze, every policy from the URLB start (``reset="urlb"``: top-left room): the share of visits in
  each room, the rooms visited, the visited fraction of the free area (50 x 50 cells) and how many
  of the 20 evaluation goals some state reaches;
- walker, quadruped (and cheetah): the distributions of the torso height (quadruped: centre of
  mass, and how upright the torso is) and of the forward speed, from the stored physics
  (percentiles, share above URLB's stand height / walk speed), and the mean relabelled reward of
  each task.

Speed: CPU seconds of this process (``time.process_time``, one thread with OMP_NUM_THREADS=1;
the machine is shared, so wall time is reported too but says little), the RND agent's steady rate
after its uniform seed steps, and its extrapolation to 1M transitions.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/dataset_coverage.py --seed 0 --steps 20000 --domains
point_mass_maze walker``. Domains merge into ``results/dataset_coverage/dataset_coverage.json`` (a rerun replaces
its domains); ``dataset_coverage.md`` beside it is rewritten from it, with one PNG per domain
(``<domain>.png``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from dm_control.suite import walker

import sb3_sc  # noqa: F401  (registers the SC/* ids)
import sc_envs
from sb3_sc import OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.exploration import CPU_SIZES, RNDExplorer
from sb3_sc.viz.figures import pyplot, save_png
from sc_envs import dmc

RESULTS = Path(__file__).resolve().parents[2] / "results" / "dataset_coverage"
POLICIES = ("random", "ou", "rnd")
ROOMS = ("top-left", "top-right", "bottom-left", "bottom-right")  # the URLB goals' room order
# (column of physics_quantities, label, threshold reported as a share) per robot domain
HEIGHT = {"walker": (0, "torso height", walker._STAND_HEIGHT), "quadruped": (2, "centre-of-mass height", None)}
UPRIGHT = {"quadruped": (0, "upright (torso z-axis . world z)", 0.9)}
SPEED = {"walker": (2, "forward speed", dmc.WALKER_SPEEDS["walk"]),
         "quadruped": (1, "forward speed", dmc.QUADRUPED_SPEEDS["walk"]),
         "cheetah": (0, "forward speed", dmc.CHEETAH_SPEEDS["walk"][0])}


class _TimedExplorer(RNDExplorer):
    """The RND agent, noting the CPU clock when its seed steps end (the steady rate is timed from there)."""

    learning_clock: float = float("nan")

    def observe(self, obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray, terminated: bool,
                truncated: bool) -> None:
        super().observe(obs, action, next_obs, terminated, truncated)
        if self.steps == self.sizes.learning_starts:
            self.learning_clock = time.process_time()


def collect(domain: str, policy: str, steps: int, seed: int) -> tuple[OfflineDataset, dict[str, Any]]:
    """One dataset and its cost; mazes start every policy at the URLB start."""
    env = gym.make(sc_envs.env_id(domain))
    reset = "urlb" if sc_envs.geometry(domain) is not None else None
    cpu, wall = time.process_time(), time.perf_counter()
    explorer = _TimedExplorer(env, buffer_size=min(steps, 1_000_000), seed=seed) if policy == "rnd" else None
    data = OfflineDataset.collect(env, steps, policy=explorer or policy, seed=seed, reset=reset)
    end_cpu, end_wall = time.process_time(), time.perf_counter()
    env.close()
    speed: dict[str, Any] = {"cpu_s": end_cpu - cpu, "wall_s": end_wall - wall,
                             "transitions_per_cpu_s": steps / (end_cpu - cpu)}
    if explorer is not None and steps > explorer.sizes.learning_starts:
        seed_steps = explorer.sizes.learning_starts
        steady = (steps - seed_steps) / (end_cpu - explorer.learning_clock)
        seed_cpu = explorer.learning_clock - cpu
        speed.update(steady_transitions_per_cpu_s=steady, seed_phase_cpu_s=seed_cpu,
                     hours_for_1m_one_thread=(seed_cpu + (1_000_000 - seed_steps) / steady) / 3600)
    print(f"{domain} {policy}: {steps:,} transitions in {speed['cpu_s']:.0f} CPU s ({speed['wall_s']:.0f} wall s)",
          flush=True)
    return data, speed


def maze_coverage(domain: str, data: OfflineDataset) -> dict[str, Any]:
    """Visits per room, rooms visited, visited free area and evaluation goals reached."""
    geometry = sc_envs.geometry(domain)
    assert geometry is not None
    xy = data.physics[:, :2]
    room = (xy[:, 0] > 0).astype(int) + 2 * (xy[:, 1] < 0)
    share = np.bincount(room, minlength=4) / len(xy)
    goals = [g for g in sc_envs.tasks(domain) if g.startswith("goal_")]
    reached = [g for g in goals if _at_goal(domain, g, data.physics).any()]
    return {"room_share": dict(zip(ROOMS, share.round(4).tolist())), "rooms_visited": int((share > 0).sum()),
            "free_area_visited": round(geometry.coverage(xy)[0], 4), "goals_reached": len(reached),
            "goals": len(goals)}


def _at_goal(domain: str, goal: str, physics: np.ndarray) -> np.ndarray:
    fn = sc_envs.success_fn(domain, goal)
    assert fn is not None
    return fn(physics)


def _distribution(x: np.ndarray, threshold: float | None) -> dict[str, float]:
    out = {f"p{q}": round(float(np.percentile(x, q)), 3) for q in (5, 50, 95)}
    out["max"] = round(float(x.max()), 3)
    if threshold is not None:
        out["share_above"] = round(float((x >= threshold).mean()), 4)
        out["threshold"] = threshold
    return out


def _quantities(domain: str) -> list[tuple[int, str, float | None]]:
    """(column, label, threshold) of each distribution reported for a robot, in table order."""
    return [spec for spec in (HEIGHT.get(domain), UPRIGHT.get(domain), SPEED[domain]) if spec is not None]


def robot_coverage(domain: str, data: OfflineDataset) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Height and speed distributions and each task's mean relabelled reward; also the raw series (for plots)."""
    q = dmc.physics_quantities(domain, data.physics)
    specs = _quantities(domain)
    out: dict[str, Any] = {label: _distribution(q[:, col], threshold) for col, label, threshold in specs}
    out["mean_task_reward"] = {t: round(float(dmc.reward_from_quantities(domain, t, q).mean()), 4)
                               for t in sc_envs.tasks(domain)}
    return out, {label: q[:, col] for col, label, _ in specs}


def plot(domain: str, datasets: dict[str, OfflineDataset], series: dict[str, dict[str, np.ndarray]],
         path: Path) -> Path:
    """Maze: a visit heatmap per policy (log counts, walls grey). Robots: every policy's histograms overlaid."""
    plt = pyplot()
    geometry = sc_envs.geometry(domain)
    if geometry is not None:
        fig, axes = plt.subplots(1, len(datasets), figsize=(4 * len(datasets), 3.8))
        b = geometry.bounds
        _, _, free = geometry.grid(50)
        cmap = plt.get_cmap("viridis").copy()
        cmap.set_bad("lightgrey")  # walls
        for ax, (policy, data) in zip(np.atleast_1d(axes), datasets.items()):
            fraction, counts = geometry.coverage(data.physics[:, :2], 50)
            ax.imshow(np.ma.masked_where(~free, np.log10(1 + counts)), origin="lower",
                      extent=(b.x_min, b.x_max, b.y_min, b.y_max), cmap=cmap)
            ax.set_title(f"{policy}: {100 * fraction:.1f}% of free area", fontsize=9)
    else:
        labels = list(next(iter(series.values())))
        fig, axes = plt.subplots(1, len(labels), figsize=(4.5 * len(labels), 3.5))
        for ax, label in zip(np.atleast_1d(axes), labels):
            for policy, s in series.items():
                ax.hist(s[label], bins=60, histtype="step", density=True, label=policy)
            ax.set_xlabel(label)
            ax.set_yscale("log")
            ax.legend(fontsize=8)
    steps = len(next(iter(datasets.values())))
    fig.suptitle(f"{domain}: {steps:,} transitions per policy (URLB start)", fontsize=10)
    return save_png(fig, path)


def run_domain(domain: str, steps: int, seed: int, policies: tuple[str, ...]) -> dict[str, Any]:
    datasets, series, result = {}, {}, {}
    for policy in policies:
        data, speed = collect(domain, policy, steps, seed)
        if sc_envs.geometry(domain) is not None:
            coverage = maze_coverage(domain, data)
        else:
            coverage, series[policy] = robot_coverage(domain, data)
        datasets[policy] = data
        result[policy] = {**coverage, "speed": speed}
    figure = plot(domain, datasets, series, RESULTS / f"{domain}.png")
    return {"steps": steps, "seed": seed, "policies": result, "figure": figure.name}


def _row(domain: str, policy: str, r: dict[str, Any]) -> str:
    speed = r["speed"]
    cost = (f"{speed['steady_transitions_per_cpu_s']:,.0f} /s, 1M: {speed['hours_for_1m_one_thread']:.2f} h"
            if "steady_transitions_per_cpu_s" in speed else f"{speed['transitions_per_cpu_s']:,.0f} /s")
    if sc_envs.geometry(domain) is not None:
        rooms = " / ".join(f"{100 * r['room_share'][room]:.1f}" for room in ROOMS)
        return (f"| {policy} | {rooms} | {r['rooms_visited']} | {100 * r['free_area_visited']:.1f}% | "
                f"{r['goals_reached']}/{r['goals']} | {cost} |")
    dists = [r[label] for _, label, _ in _quantities(domain)]
    cells = [f"{d['p50']:.2f} / {d['p95']:.2f} / {d['max']:.2f}"
             + (f" ({100 * d['share_above']:.1f}% >= {d['threshold']:g})" if "share_above" in d else "")
             for d in dists]
    rewards = ", ".join(f"{t} {r['mean_task_reward'][t]:.3f}" for t in sc_envs.tasks(domain))
    return f"| {policy} | {' | '.join(cells)} | {rewards} | {cost} |"


def markdown(result: dict[str, Any]) -> str:
    lines = ["# Dataset coverage: RND against random and OU play at the same size", "",
             "Every policy collects from the env's standard reset (maze: the URLB start, the top-left room). "
             "RND is `OfflineDataset.collect(policy=\"rnd\")` at `sb3_sc.exploration.CPU_SIZES` "
             f"({result['rnd_sizes']}). Costs are CPU seconds of one thread (OMP_NUM_THREADS=1, "
             "`time.process_time`) on a machine shared with other jobs (wall time in the JSON); "
             "RND's rate is after its uniform seed steps, and its 1M time is extrapolated from it.", ""]
    for domain, d in sorted(result["domains"].items()):
        maze = sc_envs.geometry(domain) is not None
        lines += [f"## {domain}", "", f"`{d['command']}` at `{d['commit']}`, {d['steps']:,} transitions per policy, "
                  f"seed {d['seed']}, load average {d['load_average']}. Figure: `{d['figure']}`.", ""]
        if maze:
            lines += [f"| policy | visits per room, % ({' / '.join(ROOMS)}) | rooms visited | free area visited | "
                      "eval goals reached | cost (CPU, 1 thread) |", "|---|---|---:|---:|---:|---|"]
        else:
            names = [label for _, label, _ in _quantities(domain)]
            lines += ["| policy | " + " | ".join(f"{n}: p50 / p95 / max" for n in names)
                      + " | mean task reward | cost (CPU, 1 thread) |", "|---|" + "---|" * (len(names) + 2)]
        lines += [_row(domain, p, d["policies"][p]) for p in POLICIES if p in d["policies"]] + [""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=20_000, help="transitions per policy")
    parser.add_argument("--domains", nargs="+", default=["point_mass_maze", "walker"],
                        choices=["point_mass_maze", "walker", "cheetah", "quadruped"])
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    args = parser.parse_args()
    path = RESULTS / "dataset_coverage.json"
    result = json.loads(path.read_text()) if path.exists() else {"domains": {}}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=RESULTS.parents[1]).stdout.strip()
    command = "OMP_NUM_THREADS=1 python " + " ".join(["benchmarks/studies/dataset_coverage.py", *sys.argv[1:]])
    for domain in args.domains:
        load = os.getloadavg()[0]
        d = run_domain(domain, args.steps, args.seed, tuple(args.policies))
        d.update(command=command, commit=commit, load_average=f"{load:.1f} -> {os.getloadavg()[0]:.1f}",
                 machine=platform.processor() or platform.machine(), cpus=len(os.sched_getaffinity(0)),
                 torch_threads=torch.get_num_threads())
        result["domains"][domain] = d
        result["rnd_sizes"] = ", ".join(f"{k} {v}" for k, v in asdict(CPU_SIZES).items())
        write_json(path, result)
        write_text(RESULTS / "dataset_coverage.md", markdown(result))
    print(markdown(result))


if __name__ == "__main__":
    main()
