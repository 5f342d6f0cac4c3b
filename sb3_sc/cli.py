"""The ``sb3-sc`` command (also ``python -m sb3_sc``)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym

from sb3_sc.common.datasets import OfflineDataset


def _collect(args: argparse.Namespace) -> OfflineDataset:
    env = gym.make(args.env)
    try:
        data = OfflineDataset.collect(env, args.steps, policy=args.policy, seed=args.seed, reset=args.reset)
    finally:
        env.close()
    data.save(args.out, overwrite=args.overwrite)
    print(f"wrote {data} to {args.out}")
    return data


def _info(data: OfflineDataset, heatmap: Path | None) -> None:
    print(json.dumps(data.summary(), indent=2))
    if heatmap is not None and data.domain is not None and data.domain in _maze_domains():
        from sb3_sc.viz import plot_coverage

        print(f"coverage heatmap: {plot_coverage(data, heatmap)}")


def _maze_domains() -> set[str]:
    import sc_envs

    return {d for d in sc_envs.DOMAINS if sc_envs.geometry(d) is not None}


def _demo(args: argparse.Namespace) -> None:
    out = Path(args.out)
    ns = argparse.Namespace(env="SC/point_mass_maze-v0", steps=args.steps, policy="ou", seed=args.seed,
                            reset="uniform", out=out / "dataset", overwrite=True)
    data = _collect(ns)
    _info(data, out / "coverage.png")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sb3-sc", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("collect", help="collect a reward-free dataset (ExORL layout)")
    p.add_argument("--env", required=True, help="Gymnasium id, e.g. SC/point_mass_maze-v0")
    p.add_argument("--steps", type=int, required=True, help="number of transitions")
    p.add_argument("--policy", default="random", choices=["random", "ou"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reset", default=None, choices=["urlb", "uniform"],
                   help="maze start (default uniform for mazes: random play never leaves the URLB start room)")
    p.add_argument("--out", required=True, type=Path, help="dataset folder to write")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out folder")

    p = sub.add_parser("dataset", help="inspect a dataset")
    dsub = p.add_subparsers(dest="dataset_command", required=True)
    info = dsub.add_parser("info", help="size, episodes, ranges; mazes: coverage and a heatmap PNG")
    info.add_argument("path", type=Path)
    info.add_argument("--domain", default=None, help="domain of a folder without meta.json (real ExORL data)")
    info.add_argument("--heatmap", type=Path, default=None, help="PNG path (default: <path>/coverage.png)")

    p = sub.add_parser("demo", help="the main job end to end on a small default")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=200_000, help="dataset transitions")
    p.add_argument("--out", type=Path, default=Path("runs/demo"))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "collect":
        _collect(args)
    elif args.command == "dataset":
        data = OfflineDataset.load(args.path, domain=args.domain, progress_bar=True)
        _info(data, args.heatmap or args.path / "coverage.png")
    elif args.command == "demo":
        _demo(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
