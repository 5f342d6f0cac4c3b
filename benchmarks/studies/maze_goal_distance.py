"""Which maze goals the plain SC policy misses: success per goal against its distance from the URLB start.

Reads a learning curve of the maze (``benchmarks/studies/learning_curves.py``: per checkpoint, per goal,
the success of the plain SC policy, the switch and the planning agent over 10 episodes from the URLB
start) and places each of the 20 goals by its geodesic distance from the centre of the URLB start
square (-0.22, 0.22) through the free space. The distance in env steps is estimated from the dataset:
the geodesic over the 99th percentile of the per-step displacement of its transitions (a fast, straight
mover), and the discount that the USFA's value gives a reward that far, gamma^steps. Success is averaged
over the curve's checkpoints (each goal's share of successful episodes), then compared with the distance
by Spearman's rank correlation.

Run: ``python benchmarks/studies/maze_goal_distance.py --curve results/learning_curves/maze-sc-seed0.json``
(seconds; the dataset is the curve's, under ``data/zero_shot/``). Writes
``results/learning_curves/goal_distance.{json,md,png}`` (for another curve, ``goal_distance_<curve>``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

import sc_envs
from sb3_sc import OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.experiments.grid import dataset_folder
from sc_envs import point_mass_maze

RESULTS = Path(__file__).resolve().parents[2] / "results" / "learning_curves"
URLB_START = (-0.22, 0.22)  # the centre of the start square, x in [-0.29, -0.15], y in [0.15, 0.29]
ORDER = ("sc", "switch", "plan")  # the columns: the plain policy first


def dataset_speed(data: OfflineDataset) -> float:
    """A fast, straight mover's displacement per env step: the 99th percentile of the transitions' xy steps."""
    return float(np.percentile(np.linalg.norm(data.next_observations[:, :2] - data.observations[:, :2], axis=1), 99))


def goal_rows(curve: dict[str, Any], speed: float, gamma: float) -> list[dict[str, Any]]:
    """Per goal: target, geodesic, estimated steps, gamma^steps, mean success of each agent over the points."""
    seen = curve["points"][0]["agents"]
    agents = [a for a in ORDER if a in seen] + [a for a in seen if a not in ORDER]
    tasks = sorted(curve["points"][0]["agents"][agents[0]])
    targets = np.array([point_mass_maze.task_target(t) for t in tasks])
    starts = np.repeat(np.array([URLB_START]), len(tasks), axis=0)
    geodesic = sc_envs.geometry("point_mass_maze").geodesic(starts, targets).reshape(-1)
    rows = []
    for task, target, distance in zip(tasks, targets, geodesic, strict=True):
        steps = float(distance / speed)
        success = {agent: float(np.mean([p["agents"][agent][task]["success"] for p in curve["points"]]))
                   for agent in agents}
        rows.append({"task": task, "target": target.round(3).tolist(), "geodesic": float(distance), "steps": steps,
                     "discount": float(gamma**steps), "success": success})
    return sorted(rows, key=lambda r: r["geodesic"])


def markdown(result: dict[str, Any]) -> str:
    rows, stats = result["rows"], result["spearman"]
    agents = list(stats)
    lines = ["# Maze goals the plain SC policy misses: success against distance", "",
             f"`{result['command']}`", "",
             f"Curve: `{result['curve']}` (checkpoints {', '.join(f'{s // 1000}k' for s in result['steps'])}; "
             f"commit {result['commit'][:10]}). Geodesic from the URLB start's centre {URLB_START}; steps = "
             f"geodesic / {result['speed']:.5f} (the dataset's 99th percentile of per-step displacement, "
             f"`{result['dataset']}`); discount = gamma^steps at the curve's gamma {result['gamma']}. Success: "
             f"each goal's share of successful episodes ({result['episodes']} per checkpoint), averaged over the "
             "checkpoints.", "",
             "| goal | target | geodesic | steps (est.) | gamma^steps | " + " | ".join(agents) + " |",
             "|---|---|---:|---:|---:|" + "---:|" * len(agents)]
    for r in rows:
        s = r["success"]
        lines.append(f"| {r['task']} | ({r['target'][0]:.2f}, {r['target'][1]:.2f}) | {r['geodesic']:.2f} | "
                     f"{r['steps']:.0f} | {r['discount']:.3f} | " + " | ".join(f"{100 * s[a]:.0f}%" for a in agents)
                     + " |")
    lines += ["", f"Spearman rank correlation of success with the geodesic, over the {len(rows)} goals: "
              + "; ".join(f"{a} {stats[a]['rho']:.2f} (p = {stats[a]['p']:.1g})" for a in agents) + ".", "",
              f"![success against distance]({result['figure']})", ""]
    return "\n".join(lines)


def plot(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for agent, marker in zip(result["spearman"], "osD", strict=False):
        ax.scatter([r["steps"] for r in rows], [100 * r["success"][agent] for r in rows], marker=marker,
                   label=agent, alpha=0.8)
    ax.set_xlabel(f"estimated steps from the URLB start (gamma = {result['gamma']})")
    ax.set_ylabel("success (% of episodes)")
    for steps in (100, 200, 400):
        ax.axvline(steps, color="grey", lw=0.5)
        ax.text(steps, 102, f"gamma^n = {result['gamma'] ** steps:.2f}", fontsize=7, ha="center")
    ax.set_ylim(-5, 110)
    ax.legend(loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--curve", type=Path, default=RESULTS / "maze-sc-seed0.json")
    parser.add_argument("--data", type=Path, default=Path("data/zero_shot"), help="the grid's dataset folders")
    parser.add_argument("--out", type=Path, default=None, help="default: results/learning_curves/goal_distance "
                        "(for maze-sc), else goal_distance_<curve>")
    args = parser.parse_args()
    curve = json.loads(args.curve.read_text())
    if args.out is None:
        args.out = RESULTS / ("goal_distance" if curve["curve"] == "maze-sc" else f"goal_distance_{curve['curve']}")
    spec = {k: v for k, v in curve["dataset"].items() if k != "digest"}
    dataset = dataset_folder(args.data, curve["env_id"], spec)
    data = OfflineDataset.load(dataset)
    if data.digest() != curve["dataset"]["digest"]:
        raise SystemExit(f"{dataset} is not the data the curve trained on (digest {data.digest()}, the curve's "
                         f"{curve['dataset']['digest']})")
    speed = dataset_speed(data)
    gamma = float(curve["config"]["gamma"])
    rows = goal_rows(curve, speed, gamma)
    spearman = {}
    for agent in rows[0]["success"]:
        rho, p = spearmanr([r["geodesic"] for r in rows], [r["success"][agent] for r in rows])
        spearman[agent] = {"rho": float(rho), "p": float(p)}
    result = {"command": f"python benchmarks/studies/maze_goal_distance.py --curve {args.curve}",
              "curve": str(args.curve), "dataset": str(dataset), "episodes": curve["episodes"],
              "figure": args.out.with_suffix(".png").name,
              "commit": curve["points"][-1]["commit"], "steps": [p["step"] for p in curve["points"]],
              "speed": speed, "gamma": gamma, "rows": rows, "spearman": spearman}
    write_json(args.out.with_suffix(".json"), result)
    plot(result, args.out.with_suffix(".png"))
    text = markdown(result)
    write_text(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
