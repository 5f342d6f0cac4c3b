"""Update speed: gradient steps/s of one full SCTD3 step (every part) at the `cpu` and `paper` sizes,
and the achieved FLOP/s as a fraction of this machine's dense fp32 matmul peak, measured in the same run.

Writes ``results/update_speed.{json,md}``. Run: ``python benchmarks/update_speed.py --seed 0``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import gymnasium as gym
import torch
from torch.utils.flop_counter import FlopCounterMode

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.zoo import load_preset

RESULTS = Path(__file__).resolve().parents[1] / "results"
ENV = "SC/point_mass_maze-v0"


def matmul_peak(n: int = 2048, repeats: int = 10) -> float:
    """Dense fp32 matmul FLOP/s on this machine (best of ``repeats``)."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    return 2 * n**3 / best


def step_speed(size: str, data: OfflineDataset, seed: int, steps: int) -> dict[str, float]:
    args = load_preset(ENV, size)
    for key in ("n_timesteps", "dataset"):
        args.pop(key)
    model = SCTD3("MlpPolicy", gym.make(ENV), dataset=data, seed=seed, **args)
    model.learn(3)  # warm-up: K-Means initialisation, allocator
    with FlopCounterMode(display=False) as counter:
        model.train(1, model.batch_size)
    flops = counter.get_total_flops()
    start = time.perf_counter()
    model.train(steps, model.batch_size)
    seconds = (time.perf_counter() - start) / steps
    return {"batch_size": model.batch_size, "hidden_dim": args["policy_kwargs"]["hidden_dim"],
            "task_dim": model.task_dim, "ms_per_step": 1000 * seconds, "steps_per_s": 1 / seconds,
            "gflop_per_step": flops / 1e9, "gflop_per_s": flops / seconds / 1e9}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cpu-steps", type=int, default=100)
    parser.add_argument("--paper-steps", type=int, default=5)
    args = parser.parse_args()
    env = gym.make(ENV)
    data = OfflineDataset.collect(env, 20_000, policy="ou", seed=args.seed, progress_bar=False)
    peak = matmul_peak()
    sizes = {"cpu": step_speed("cpu", data, args.seed, args.cpu_steps),
             "paper": step_speed("paper", data, args.seed, args.paper_steps)}
    for row in sizes.values():
        row["fraction_of_fp32_peak"] = row["gflop_per_s"] * 1e9 / peak
    result = {"command": "python benchmarks/update_speed.py", "torch_threads": torch.get_num_threads(),
              "cpus": len(os.sched_getaffinity(0)), "fp32_matmul_peak_gflop_per_s": peak / 1e9, "sizes": sizes}
    write_json(RESULTS / "update_speed.json", result)
    lines = ["# SCTD3 update speed (one full step: goal reacher, encoder, K-Means, USFA, actor)", "",
             f"`{result['command']}` on {result['cpus']} CPUs, {result['torch_threads']} torch threads; dense fp32 "
             f"matmul peak measured in the same run: {peak / 1e9:.0f} GFLOP/s.", "",
             "| size | batch | hidden | ms/step | steps/s | GFLOP/step | GFLOP/s | % of fp32 peak |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for name, r in sizes.items():
        lines.append(f"| {name} | {r['batch_size']} | {r['hidden_dim']} | {r['ms_per_step']:.1f} | "
                     f"{r['steps_per_s']:.1f} | {r['gflop_per_step']:.2f} | {r['gflop_per_s']:.0f} | "
                     f"{100 * r['fraction_of_fp32_peak']:.0f}% |")
    write_text(RESULTS / "update_speed.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
