"""How much `make demo`'s numbers move with the seed: the demo run end to end for several seeds.

Each seed runs ``python -m sb3_sc demo --seed N --out runs/demo_seeds/seedN`` (dataset, cpu-preset
training, the 24 maze tasks for the plain SC policy and the planning agent), skipped where its
``report.json`` exists. The table gives, per seed, the share of the 20 goals reached (an episode's
success: the goal at the end, 10 episodes per goal) by both agents and the mean return of the other
tasks, then the spread over seeds, with the machine, torch, thread count and commit that ran them:
torch picks its kernels by CPU, so another CPU gives other numbers for the same seed.

Run: ``OMP_NUM_THREADS=1 nohup nice -n 5 python benchmarks/studies/demo_seeds.py --seeds 0 1 2 &``
(about 40 minutes per seed on one core). Writes ``results/demo/seeds.{json,md}`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import describe_machine, machine_line
from sb3_sc.experiments.provenance import git_revision, revision_label


def run_seed(seed: int, runs: Path) -> dict[str, Any]:
    """The demo for ``seed`` (run unless its report exists): its report, wall time and commit."""
    out = runs / f"seed{seed}"
    stamp = out / "demo_run.json"
    if not (out / "report.json").is_file():
        start, revision = time.time(), git_revision()
        subprocess.run([sys.executable, "-m", "sb3_sc", "demo", "--seed", str(seed), "--out", str(out)], check=True)
        write_json(stamp, {"wall_s": round(time.time() - start, 1), **revision})
    return {"report": json.loads((out / "report.json").read_text()),
            **(json.loads(stamp.read_text()) if stamp.is_file() else {"wall_s": None, "commit": None})}


def scores(report: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Per agent: the share of goal episodes that succeeded and the mean return of the other tasks."""
    per_agent = {"SC policy": report["tasks"], **report.get("agents", {})}
    out = {}
    for agent, tasks in per_agent.items():
        goals = [r["success"] for t, r in tasks.items() if t.startswith("goal_")]
        others = [r["return"] for t, r in tasks.items() if not t.startswith("goal_")]
        out[agent] = {"goal_success": float(np.mean(goals)) if goals else float("nan"),
                      "other_return": float(np.mean(others)) if others else float("nan")}
    return out


def report_md(rows: dict[int, dict[str, Any]], machine: dict[str, Any]) -> str:
    agents = list(next(iter(rows.values()))["scores"])
    lines = ["# `make demo` across seeds", "",
             "`OMP_NUM_THREADS=1 python benchmarks/studies/demo_seeds.py --seeds "
             f"{' '.join(map(str, rows))}` (each seed: `python -m sb3_sc demo --seed N`).", "",
             "| seed | " + " | ".join(f"{a}: goals reached | {a}: mean return of the other tasks" for a in agents)
             + " | wall time | commit |",
             "|---:|" + "---:|---:|" * len(agents) + "---:|---|"]
    for seed, row in rows.items():
        cells = [f"{100 * row['scores'][a]['goal_success']:.0f}% | {row['scores'][a]['other_return']:.1f}"
                 for a in agents]
        wall = "-" if row["wall_s"] is None else f"{row['wall_s'] / 60:.0f} min"
        commit = revision_label(row) if row["commit"] else "not recorded"
        lines.append(f"| {seed} | " + " | ".join(cells) + f" | {wall} | {commit} |")
    spread = []
    for a in agents:
        goal = [100 * row["scores"][a]["goal_success"] for row in rows.values()]
        spread.append(f"{a}: goals reached {min(goal):.0f}-{max(goal):.0f}% (mean {np.mean(goal):.0f}%)")
    lines += ["", (f"Over the {len(rows)} seeds: " if len(rows) > 1 else "One seed: ") + "; ".join(spread) + ".", "",
              f"Machine: {machine_line(machine)}. Other CPUs give other numbers for the same seed (torch picks its "
              "kernels by CPU).", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--runs", type=Path, default=Path("runs/demo_seeds"))
    parser.add_argument("--out", type=Path, default=Path("results/demo/seeds"), help="writes <out>.json and <out>.md")
    args = parser.parse_args()
    machine = describe_machine()  # the demo's subprocesses inherit this process's OMP_NUM_THREADS
    rows = {}
    for seed in args.seeds:
        run = run_seed(seed, args.runs)
        rows[seed] = {"scores": scores(run["report"]), "wall_s": run["wall_s"], "commit": run["commit"],
                      "dirty": run.get("dirty", False)}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.out.with_suffix(".json"), {"seeds": rows, "machine": machine})
        write_text(args.out.with_suffix(".md"), report_md(rows, machine))
    print(args.out.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
