"""Does keeping the USFA's actor near the data's actions stop psi's value from crossing the maze's walls?

``results/usfa_calibration/`` (maze_40k, maze_80k) finds that with more gradient steps psi promises the far rooms'
goals along episodes that never reach them, and the plain SC policy falls from 36% of the 20 goals at 40k to 21%
at 80k: the USFA's target bootstraps on the actor's own action, which nothing offline keeps to the transitions the
data holds. This study branches the maze learning curve (``learning_curves.py``, ``maze-sc``) at a checkpoint and
trains on with the USFA's actor by TD3+BC (``bc_alpha``, a study lever of ``levers.py``: -alpha Q / mean|Q| +
||pi(s; w) - a||^2), everything else as the curve, evaluating like the curve (the 20 goals; the plain policy,
the switch and plan modes) every ``--eval-every`` steps. ``--bc-alpha none`` is the control: the same branch with
plain TD3, whose points differ from the curve's only by the random stream after the checkpoint. ``--cql-alpha``
makes psi conservative instead (``cql_alpha``, the other lever of ``levers.py``: Eq. (7)'s loss plus alpha
(logsumexp_a Q - Q(s, a_data)) / mean|Q|), for ``results/psi_greedy/``'s finding that psi overvalues actions
away from the policy's.

Resumable: a checkpoint after each point under ``runs/maze_bc_branch/``. Writes
``results/maze_bc_branch/<name>.json`` and a README table.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/maze_bc_branch.py --checkpoint runs/maze_ckpt/sc_40k.zip
--steps 60000 --bc-alpha 2.5`` (about 30 minutes per 10k steps on 2 cores).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import time
from pathlib import Path
from typing import Any

import torch
from learning_curves import CURVES, ROOT, Trainer, evaluate, goal_success, machine
from stable_baselines3.common.save_util import load_from_zip_file

from sb3_sc import pipeline
from sb3_sc.common.io import write_json, write_text
from sb3_sc.experiments.grid import dataset_folder, dataset_spec
from sb3_sc.experiments.provenance import git_revision, revision_label

RESULTS = ROOT / "results" / "maze_bc_branch"
CURVE = "maze-sc"


class BranchTrainer(Trainer):
    """The trainer of a curve with levers (``bc_alpha``, ``cql_alpha``; None: plain TD3), started from a
    checkpoint of another run."""

    def branch_from(self, checkpoint: Path) -> None:
        """Start from another run's saved model (its parameters and gradient step)."""
        model = self.models[self.curve.algo]
        model.set_parameters(str(checkpoint), exact_match=True)
        saved, _, _ = load_from_zip_file(checkpoint, device="cpu")
        model._n_updates = model.num_timesteps = int(saved["_n_updates"])

def report(runs: dict[str, dict[str, Any]]) -> str:
    curve_file = ROOT / "results" / "learning_curves" / f"{CURVE}-seed0.json"
    curve_points = {p["step"]: p["agents"] for p in json.loads(curve_file.read_text())["points"]} \
        if curve_file.exists() else {}
    lines = ["# The maze curve branched with the USFA's levers: its actor by TD3+BC, or a conservative psi (CQL)", "",
             "Goal success of the 20 maze goals (10 episodes each), the branch beside the curve (`maze-sc`, seed 0, "
             "plain TD3) at the same gradient steps. `benchmarks/studies/maze_bc_branch.py`.", "",
             "| run | command | step | sc | switch | plan | curve: sc | curve: switch | curve: plan |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for name, run in runs.items():
        for point in run["points"]:
            agents, curve = point["agents"], curve_points.get(point["step"], {})
            cells = [f"{goal_success(agents[a]):.0f}%" for a in ("sc", "switch", "plan")]
            cells += [f"{goal_success(curve[a]):.0f}%" if a in curve else "-" for a in ("sc", "switch", "plan")]
            lines.append(f"| {name} | `{run['command']}` | {point['step']} | " + " | ".join(cells) + " |")
    commits = sorted({revision_label(p) for run in runs.values() for p in run["points"]})
    lines += ["", f"Commits: {', '.join(commits)}. Machine: as each point of the json records.", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", type=Path, required=True, help="the curve's saved model to branch from")
    parser.add_argument("--steps", type=int, required=True, help="train the branch to this gradient step")
    parser.add_argument("--bc-alpha", type=lambda v: None if v == "none" else float(v), default=2.5,
                        help='TD3+BC\'s alpha; "none": plain TD3, the control branch')
    parser.add_argument("--cql-alpha", type=float, default=None, help="CQL's alpha for psi (default: none)")
    parser.add_argument("--eval-every", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "zero_shot", help="dataset folders")
    args = parser.parse_args()
    torch.set_num_threads(1)
    revision = git_revision()
    if revision["dirty"]:
        raise SystemExit("the tree has uncommitted changes: commit them (every point names its commit)")
    curve = CURVES[CURVE]
    spec = dataset_spec(curve.env_id, "cpu", {})
    data = pipeline.dataset_for(curve.env_id, {"dataset": spec}, dataset_folder(args.data, curve.env_id, spec),
                                spec["seed"])
    alpha = "none" if args.bc_alpha is None else f"{args.bc_alpha:g}"
    conservative = "" if args.cql_alpha is None else f"-cql{args.cql_alpha:g}"
    name = f"bc{alpha}{conservative}-from-{args.checkpoint.stem}-seed{args.seed}"
    folder = ROOT / "runs" / "maze_bc_branch" / name
    branch = dataclasses.replace(curve, levers={"bc_alpha": args.bc_alpha, "cql_alpha": args.cql_alpha})
    trainer = BranchTrainer(branch, data, args.seed, folder / "checkpoint", folder / "logs", curve.overrides)
    out = RESULTS / f"{name}.json"
    record = json.loads(out.read_text()) if out.exists() else None
    if not trainer.load():
        trainer.branch_from(args.checkpoint)
        record = None  # no checkpoint of the branch: it starts again from the curve's
    if record is None:
        record = {"command": f"python benchmarks/studies/maze_bc_branch.py --checkpoint {args.checkpoint} --steps "
                             f"{args.steps} --bc-alpha {alpha}"
                             + ("" if args.cql_alpha is None else f" --cql-alpha {args.cql_alpha:g}")
                             + f" --seed {args.seed}",
                  "branched_at": trainer.step, "bc_alpha": args.bc_alpha, "cql_alpha": args.cql_alpha,
                  "dataset": data.digest(), "points": []}
    first = trainer.step
    for step in range(first + args.eval_every, args.steps + 1, args.eval_every):
        start = time.perf_counter()
        trainer.train_to(step)
        trained = time.perf_counter() - start
        agents = evaluate(trainer)
        trainer.save()
        record["points"].append({"step": step, "commit": revision["commit"], "dirty": revision["dirty"],
                                 "machine": machine(), "train_s": round(trained, 1),
                                 "finished": datetime.datetime.now().isoformat(timespec="seconds"),
                                 "agents": agents})
        write_json(out, record)
        print(f"{name} at {step}: " + ", ".join(f"{a} {goal_success(agents[a]):.0f}%" for a in agents), flush=True)
    runs = {p.stem: json.loads(p.read_text()) for p in sorted(RESULTS.glob("*.json"))}
    write_text(RESULTS / "README.md", report(runs))


if __name__ == "__main__":
    main()
