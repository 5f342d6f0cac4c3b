"""What the studies of one saved maze checkpoint share: their arguments, the loading, provenance and the README.

``psi_greedy.py``, ``psi_horizon.py`` and ``psi_waypoints.py`` each measure one saved SCTD3 (a learning curve's
checkpoint, or a study branch's) on the data it trained on, write one json per checkpoint and setting, and
rewrite their README from every json in their results folder.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from levers import LeverSCTD3
from stable_baselines3.common.save_util import load_from_zip_file

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.io import write_json
from sb3_sc.common.machine import describe_machine, machine_line
from sb3_sc.experiments.provenance import file_digest, git_revision


def add_checkpoint_arguments(parser: argparse.ArgumentParser) -> None:
    """``--model``, ``--dataset``, ``--seed`` and ``--label``."""
    parser.add_argument("--model", type=Path, required=True, help="a saved SCTD3 (or LeverSCTD3) of the maze")
    parser.add_argument("--dataset", type=Path, required=True, help="the dataset folder it trained on")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--label", help="the checkpoint's name in the table (default: the file's stem)")


def load_checkpoint(args: argparse.Namespace) -> SCTD3:
    """The saved model with its dataset, its random streams (torch's and its batch sampler's) seeded by ``--seed``."""
    saved, _, _ = load_from_zip_file(args.model, device="cpu")
    cls = LeverSCTD3 if "levers" in saved else SCTD3  # a study branch's checkpoint (maze_bc_branch.py)
    model = cls.load(args.model, dataset=OfflineDataset.load(args.dataset), device="cpu")
    model.set_random_seed(args.seed)  # after loading, which seeds torch with the saved seed
    model.sampler.generator.manual_seed(args.seed)
    return model


def provenance(script: str, args: argparse.Namespace, options: str) -> dict[str, Any]:
    """The row's command (the script's ``options`` between the checkpoint's arguments), commit, machine, checkpoint
    name and model digest."""
    command = (f"python benchmarks/studies/{script} --model {args.model} --dataset {args.dataset} {options} "
               f"--seed {args.seed}" + (f" --label {args.label}" if args.label else ""))
    return {"command": command, "commit": git_revision(), "machine": describe_machine(),
            "checkpoint": args.label or args.model.stem, "model_digest": file_digest(args.model)}


def save_row(results: Path, name: str, row: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Write ``row`` as ``results/<name>.json``; returns every row there by name, for the README."""
    write_json(results / f"{name}.json", row)
    return {path.stem: json.loads(path.read_text()) for path in sorted(results.glob("*.json"))}


def commands_and_machines(rows: dict[str, dict[str, Any]]) -> list[str]:
    """The README's closing lines: each row's command and machine."""
    return ["", "Commands and machines:", ""] + [f"- `{row['command']}`; {machine_line(row['machine'])}"
                                                 for row in rows.values()]
