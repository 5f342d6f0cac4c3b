"""Same seed, same losses: the first gradient steps of each agent under this tree and under a reference
tree (the commit before a change), compared loss by loss.

The agents (tiny networks, seed 0) learn offline from one small maze dataset, collected once and read
from disk by both trees: SCTD3 (minpath + K-Means; minpath + K-Centers with 3-step goal targets;
Laplacian; the graph and temporal latents), GoalTD3, FBTD3, and SB3's own TD3 on
``to_replay_buffer(rewards=...)`` (the oracle). Every
loss the agent logs is kept at every step; the check passes when all are bit-identical. Each run is a
fresh process (one torch thread), importing ``sb3_sc`` from the reference path or from this tree.

A reference path holds the old commit's ``sb3_sc`` and ``sc_envs``::

    git worktree add --detach /tmp/ref <commit>
    mkdir /tmp/ref_path && ln -s /tmp/ref/sb3_sc /tmp/ref_path/ && ln -s /tmp/ref/envs /tmp/ref_path/sc_envs
    python benchmarks/regression/same_losses.py --reference /tmp/ref_path

Exits 1 when a loss differs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

MAZE = "SC/point_mass_maze-v0"
TINY = {"hidden_dim": 32, "feature_dim": 16, "encoder_hidden_dim": 32}
# the defaults of 0.1.0 spelled out (0.2.0 moved them to the cpu preset's), in names both releases accept
OLD_DEFAULTS = {"learning_rate": 1e-4}
OLD_GOAL_MIX = {"goal_mix": (0.5, 0.0, 0.5)}
SC_TINY = {"n_clusters": 6, "latent_dim": 4, "policy_kwargs": TINY, **OLD_DEFAULTS, **OLD_GOAL_MIX}
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "sctd3": ("SCTD3", SC_TINY),
    "sctd3_kcenters_goal_n_step3": ("SCTD3", {**SC_TINY, "clustering": "kcenters", "goal_n_step": 3,
                                              "kcenters_interval": 100, "kcenters_points": 500}),
    "sctd3_laplacian": ("SCTD3", {**{k: v for k, v in SC_TINY.items() if k != "goal_mix"},
                                  "features": "laplacian"}),
    "sctd3_graph": ("SCTD3", {**SC_TINY, "features": "graph", "policy_kwargs": {**TINY, "graph_kwargs": {
        "n_cells": 20, "graph_start": 50, "rebuild_every": 200, "max_transitions": 2_000}}}),
    "sctd3_temporal": ("SCTD3", {**{k: v for k, v in SC_TINY.items() if k != "goal_mix"}, "features": "temporal",
                                 "policy_kwargs": {**TINY, "temporal_kwargs": {"tau": 0.05}}}),
    "goaltd3": ("GoalTD3", {"policy_kwargs": {"hidden_dim": 32, "feature_dim": 16}, **OLD_DEFAULTS, **OLD_GOAL_MIX}),
    "fbtd3": ("FBTD3", {"z_dim": 8, "policy_kwargs": {"hidden_dim": 32, "feature_dim": 16,
                                                      "backward_hidden_dim": 32}, **OLD_DEFAULTS}),
    "sb3_td3_oracle": ("TD3", {"policy_kwargs": {"net_arch": [32, 32]}}),
}


def run(variant: str, dataset: Path, steps: int) -> list[dict[str, float]]:
    """The losses ``variant`` logs at each of its first ``steps`` gradient steps."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    import sb3_sc
    from sb3_sc import OfflineDataset

    torch.set_num_threads(1)
    data = OfflineDataset.load(dataset)
    algo, kwargs = VARIANTS[variant]
    if algo == "TD3":
        return run_oracle(data, steps, kwargs)
    model = getattr(sb3_sc, algo)("MlpPolicy", gym.make(MAZE), dataset=data, batch_size=64, seed=0, **kwargs)
    losses: list[dict[str, float]] = []

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            losses.append({k: float(v) for k, v in self.model._last_logs.items()})
            return True

    model.learn(steps, callback=Record())
    return losses


def run_oracle(data: Any, steps: int, kwargs: dict[str, Any]) -> list[dict[str, float]]:
    """SB3's TD3 trained step by step on the dataset relabelled for goal_00, as the experiments' oracle."""
    import gymnasium as gym
    from stable_baselines3 import TD3
    from stable_baselines3.common.logger import configure

    env = gym.make(MAZE, task="goal_00")
    model = TD3("MlpPolicy", env, buffer_size=1, learning_starts=0, batch_size=64, seed=0, **kwargs)
    model.replay_buffer = data.to_replay_buffer(env.observation_space, env.action_space,
                                                rewards=data.relabel("goal_00"), device="cpu")
    model.set_logger(configure(None, []))
    losses = []
    for _ in range(steps):
        model.train(gradient_steps=1, batch_size=model.batch_size)
        losses.append({k: float(v) for k, v in model.logger.name_to_value.items() if k.endswith("_loss")})
        model.logger.dump()
    return losses


def in_subprocess(variant: str, dataset: Path, steps: int, import_path: str | None) -> list[dict[str, float]]:
    """:func:`run` in a fresh process that imports ``sb3_sc`` from ``import_path`` (None: this tree's)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    env.pop("PYTHONPATH", None)
    if import_path is not None:
        env["PYTHONPATH"] = import_path
    cmd = [sys.executable, __file__, "--worker", variant, "--dataset", str(dataset), "--steps", str(steps)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, cwd=tempfile.gettempdir())
    result = json.loads(out.stdout.strip().splitlines()[-1])
    expected = Path(import_path or Path(__file__).resolve().parents[2]) / "sb3_sc"
    if Path(result["sb3_sc"]).resolve().parent != expected.resolve():
        raise RuntimeError(f"the run imported {result['sb3_sc']}, not {expected}")
    return result["losses"]


def compare(ours: list[dict[str, float]], theirs: list[dict[str, float]]) -> tuple[int, float, int]:
    """(steps compared, largest absolute difference, steps whose losses differ); keys must match."""
    worst, differing = 0.0, 0
    for step, (a, b) in enumerate(zip(ours, theirs, strict=True)):
        if a.keys() != b.keys():
            raise ValueError(f"step {step}: logged {sorted(a)} here, {sorted(b)} in the reference")
        gaps = [abs(a[k] - b[k]) for k in a if a[k] != b[k]]
        differing += bool(gaps)
        worst = max([worst, *gaps])
    return len(ours), worst, differing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", required=False, help="import path of the reference sb3_sc and sc_envs")
    parser.add_argument("--steps", type=int, default=1_000)
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--worker", choices=list(VARIANTS), help=argparse.SUPPRESS)
    parser.add_argument("--dataset", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        import sb3_sc

        print(json.dumps({"sb3_sc": sb3_sc.__file__, "losses": run(args.worker, args.dataset, args.steps)}))
        return
    if args.reference is None:
        parser.error("--reference is required")

    import gymnasium as gym

    from sb3_sc import OfflineDataset  # (and registers the SC/* ids)

    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        dataset = Path(tmp) / "maze"
        OfflineDataset.collect(gym.make(MAZE), 5_000, policy="ou", seed=0, progress_bar=False).save(dataset)
        print("| variant | steps | losses | steps that differ | max abs difference |\n|---|---:|---|---:|---:|")
        for variant in args.variants:
            ours = in_subprocess(variant, dataset, args.steps, None)
            theirs = in_subprocess(variant, dataset, args.steps, args.reference)
            steps, worst, differing = compare(ours, theirs)
            failed |= differing > 0
            print(f"| {variant} | {steps} | {', '.join(sorted(ours[-1]))} | {differing} | {worst:.3g} |", flush=True)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
