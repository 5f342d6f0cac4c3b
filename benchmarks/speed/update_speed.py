"""Update speed: one full SCTD3 gradient step (every part) and one GoalTD3 step at the `cpu` and `paper`
sizes, in fp32 and bf16, beside the straightforward reference step of ``benchmarks/speed/reference_step.py``;
achieved FLOP/s as a fraction of this machine's dense matmul peaks (fp32 and bf16, measured in the
same run); where the library's step spends its time (per part, matmul vs other ops vs Python); and
how to use the cores: one process with 1 or all threads, or one 1-thread process per core (seeds or
runs side by side).

Writes ``results/update_speed/update_speed.{json,md}``. Run: ``python benchmarks/speed/update_speed.py --seed 0``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from torch.profiler import ProfilerActivity, profile, record_function
from torch.utils.flop_counter import FlopCounterMode

from sb3_sc import SCTD3, GoalTD3, OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.zoo import RUN_KEYS, goal_td3_kwargs, load_preset

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference_step import ReferenceSCTD3

RESULTS = Path(__file__).resolve().parents[2] / "results" / "update_speed"
ENV = "SC/point_mass_maze-v0"
MATMULS = ("aten::addmm", "aten::mm", "aten::bmm", "aten::baddbmm")


def matmul_peak(dtype: torch.dtype, n: int = 2048, repeats: int = 10) -> float:
    """Dense matmul FLOP/s on this machine in ``dtype`` (best of ``repeats``)."""
    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    a @ b
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    return 2 * n**3 / best


def timed(step: Callable[[], Any], steps: int) -> dict[str, float]:
    """FLOPs of one call and mean seconds per call over ``steps`` calls (after one warm-up call)."""
    step()
    with FlopCounterMode(display=False) as counter:
        step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    seconds = (time.perf_counter() - start) / steps
    flops = counter.get_total_flops()
    return {"ms_per_step": 1000 * seconds, "steps_per_s": 1 / seconds, "gflop_per_step": flops / 1e9,
            "gflop_per_s": flops / seconds / 1e9}


def preset(size: str) -> dict[str, Any]:
    args = load_preset(ENV, size)
    for key in RUN_KEYS:
        args.pop(key, None)
    return args


def library(cls: type, size: str, data: OfflineDataset, seed: int, precision: str = "fp32") -> Any:
    args = goal_td3_kwargs(preset(size)) if cls is GoalTD3 else preset(size)
    model = cls("MlpPolicy", gym.make(ENV), dataset=data, seed=seed, precision=precision, **args)
    model.learn(3)  # warm-up: K-Means initialisation, allocator
    return model


def reference(size: str, data: OfflineDataset, seed: int) -> ReferenceSCTD3:
    args = preset(size)
    net = args["policy_kwargs"]
    return ReferenceSCTD3(data, args["n_clusters"], args["latent_dim"], net["hidden_dim"], net["branch_dim"],
                          net["encoder_hidden_dim"], args["learning_rate"], args["batch_size"], seed=seed)


def matmul_floor(step: Callable[[], Any], steps: int, dtype: torch.dtype, repeats: int = 5) -> dict[str, float]:
    """The step's matmuls alone: every (op, operand shapes) the profiler records in ``steps`` steps, each
    replayed in isolation on fresh ``dtype`` tensors. Their summed time is the floor of the step on this
    machine, and FLOPs / floor / peak is the best fraction of the peak that the step's shapes allow."""
    ops = {"aten::addmm": torch.addmm, "aten::mm": torch.mm, "aten::bmm": torch.bmm, "aten::baddbmm": torch.baddbmm}
    step()
    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        for _ in range(steps):
            step()
    calls: Counter[tuple[str, tuple[tuple[int, ...], ...]]] = Counter()
    for event in prof.events():  # top-level matmuls only: some call another matmul op inside
        parent = event.cpu_parent
        if event.name in ops and (parent is None or parent.name not in ops):
            calls[event.name, tuple(tuple(shape) for shape in event.input_shapes if shape)] += 1
    floor_s = flops = 0.0
    for (name, shapes), count in calls.items():
        tensors = [torch.randn(*shape, dtype=dtype) for shape in shapes]
        a, b = tensors[-2:]
        ops[name](*tensors)
        start = time.perf_counter()
        for _ in range(repeats):
            ops[name](*tensors)
        floor_s += count / steps * (time.perf_counter() - start) / repeats
        flops += count / steps * 2 * a.numel() * b.shape[-1]
    return {"matmul_floor_ms": 1000 * floor_s, "matmul_gflop": flops / 1e9, "matmul_gflop_per_s": flops / floor_s / 1e9}


def breakdown(model: SCTD3, steps: int) -> dict[str, float]:
    """ms per step of each part (profiler ranges), and of matmuls, other ops and Python overhead."""
    policy = model.policy
    parts = {"sampling": (model, "_sample_batch"), "goal_reacher": (policy.goal_reacher, "train_step"),
             "encoder": (policy.encoder, "train_step"), "clustering": (model, "_update_clusters"),
             "usfa_and_actor": (model, "_usfa_step")}
    for label, (owner, name) in parts.items():
        method = getattr(owner, name)
        setattr(owner, name, (lambda f, tag: lambda *a, **k: _in_range(tag, f, *a, **k))(method, label))
    start = time.perf_counter()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        model.train(steps, model.batch_size)
    wall = (time.perf_counter() - start) * 1000 / steps
    for owner, name in parts.values():
        vars(owner).pop(name)
    events = prof.key_averages()
    ranges = {e.key: e.cpu_time_total / 1000 / steps for e in events if e.key in parts}
    ops = [e for e in events if e.key.startswith("aten::")]
    matmul = sum(e.self_cpu_time_total for e in ops if e.key in MATMULS) / 1000 / steps
    other = sum(e.self_cpu_time_total for e in ops if e.key not in MATMULS) / 1000 / steps
    adam = sum(e.self_cpu_time_total for e in ops if "adam" in e.key) / 1000 / steps
    return {"profiled_ms_per_step": wall, **{f"{k}_ms": ranges.get(k, 0.0) for k in parts},
            "matmul_ms": matmul, "optimizer_ms": adam, "other_ops_ms": other - adam,
            "python_and_dispatch_ms": max(wall - matmul - other, 0.0)}


def _in_range(tag: str, f: Callable, *args: Any, **kwargs: Any) -> Any:
    with record_function(tag):
        return f(*args, **kwargs)


def measure(size: str, data: OfflineDataset, seed: int, steps: int) -> dict[str, Any]:
    sc = library(SCTD3, size, data, seed)
    row: dict[str, Any] = {"batch_size": sc.batch_size, "hidden_dim": preset(size)["policy_kwargs"]["hidden_dim"],
                           "task_dim": sc.task_dim}
    row["sctd3_fp32"] = timed(lambda: sc.train(1, sc.batch_size), steps)
    row["breakdown"] = breakdown(sc, max(steps // 4, 2))
    sc_bf16 = library(SCTD3, size, data, seed, "bf16")
    row["sctd3_bf16"] = timed(lambda: sc_bf16.train(1, sc_bf16.batch_size), steps)
    row["floor_fp32"] = matmul_floor(lambda: sc.train(1, sc.batch_size), max(steps // 4, 2), torch.float32)
    row["floor_bf16"] = matmul_floor(lambda: sc_bf16.train(1, sc_bf16.batch_size), max(steps // 4, 2),
                                     torch.bfloat16)
    goal = library(GoalTD3, size, data, seed)
    row["goaltd3_fp32"] = timed(lambda: goal.train(1, goal.batch_size), steps)
    row["reference_fp32"] = timed(reference(size, data, seed).step, max(steps // 2, 2))
    row["speedup_vs_reference"] = row["reference_fp32"]["ms_per_step"] / row["sctd3_fp32"]["ms_per_step"]
    return row


def cpu_step_ms(data: OfflineDataset, seed: int, steps: int) -> float:
    sc = library(SCTD3, "cpu", data, seed)
    return timed(lambda: sc.train(1, sc.batch_size), steps)["ms_per_step"]


def threads_and_processes(data: OfflineDataset, seed: int, steps: int) -> dict[str, float]:
    """cpu-size steps/s: one process with 1 thread, with all threads, and one 1-thread process per core."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    one = cpu_step_ms(data, seed, steps)
    torch.set_num_threads(threads)
    cmd = [sys.executable, __file__, "--one-thread-worker", "--seed", str(seed), "--cpu-steps", str(steps)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    workers = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env) for _ in range(threads)]
    side_by_side = [json.loads(w.communicate()[0].strip().splitlines()[-1])["ms_per_step"] for w in workers]
    return {"one_process_1_thread_steps_per_s": 1000 / one,
            f"one_process_{threads}_threads_steps_per_s": 1000 / cpu_step_ms(data, seed, steps),
            f"{threads}_processes_1_thread_total_steps_per_s": sum(1000 / ms for ms in side_by_side)}


def markdown(result: dict[str, Any]) -> str:
    fp32, bf16 = result["fp32_matmul_peak_gflop_per_s"], result["bf16_matmul_peak_gflop_per_s"]
    lines = ["# Update speed: one full SCTD3 step (goal reacher, encoder, K-Means, USFA, actor)", "",
             f"`{result['command']}` on {result['cpus']} CPUs, {result['torch_threads']} torch threads. Dense "
             f"2048x2048 matmul peaks measured in the same run: fp32 {fp32:.0f} GFLOP/s, bf16 {bf16:.0f} GFLOP/s.",
             "The reference is `benchmarks/speed/reference_step.py` (the same step written straightforwardly).", "",
             "| size | step | ms/step | steps/s | GFLOP/step | GFLOP/s | % of peak (same dtype) |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for size, row in result["sizes"].items():
        for name in ("reference_fp32", "sctd3_fp32", "sctd3_bf16", "goaltd3_fp32"):
            r = row[name]
            peak = bf16 if name.endswith("bf16") else fp32
            lines.append(f"| {size} (B={row['batch_size']}, H={row['hidden_dim']}) | {name} | {r['ms_per_step']:.1f} | "
                         f"{r['steps_per_s']:.1f} | {r['gflop_per_step']:.2f} | {r['gflop_per_s']:.0f} | "
                         f"{100 * r['gflop_per_s'] / peak:.0f}% |")
    lines += ["", "SCTD3 fp32 speed-up over the reference: " + ", ".join(
        f"{size} {row['speedup_vs_reference']:.2f}x" for size, row in result["sizes"].items()), "",
        "## How close the step's own matmuls get to the peak", "",
        "Each matmul shape of the SCTD3 step (torch profiler), replayed alone: their summed time is the floor of "
        "the step here, and matmul FLOPs / floor is the most any implementation of these shapes could reach.", "",
        "| size | dtype | SCTD3 ms/step | matmul floor ms | matmuls alone: GFLOP/s | % of the 2048x2048 peak |",
        "|---|---|---:|---:|---:|---:|"]
    for size, row in result["sizes"].items():
        for dtype, peak in (("fp32", fp32), ("bf16", bf16)):
            f = row[f"floor_{dtype}"]
            step_ms = row[f"sctd3_{dtype}"]["ms_per_step"]
            lines.append(f"| {size} | {dtype} | {step_ms:.1f} | {f['matmul_floor_ms']:.1f} | "
                         f"{f['matmul_gflop_per_s']:.0f} | {100 * f['matmul_gflop_per_s'] / peak:.0f}% |")
    lines += ["",
        "## Where the fp32 SCTD3 step spends its time (ms per step, torch profiler)", "",
        "| size | profiled step | sampling | goal reacher | encoder | clustering | USFA + actor | matmuls | "
        "Adam | other ops | Python + dispatch |", "|---|" + "---:|" * 10]
    for size, row in result["sizes"].items():
        b = row["breakdown"]
        keys = ("profiled_ms_per_step", "sampling_ms", "goal_reacher_ms", "encoder_ms", "clustering_ms",
                "usfa_and_actor_ms", "matmul_ms", "optimizer_ms", "other_ops_ms", "python_and_dispatch_ms")
        lines.append(f"| {size} | " + " | ".join(f"{b[k]:.1f}" for k in keys) + " |")
    lines += ["", "## Cores: threads or processes (cpu size, fp32 SCTD3 steps/s)", "", "| setting | steps/s |",
              "|---|---:|"]
    lines += [f"| {k.removesuffix('_steps_per_s').replace('_', ' ')} | {v:.1f} |" for k, v in result["cores"].items()]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cpu-steps", type=int, default=100)
    parser.add_argument("--paper-steps", type=int, default=5)
    parser.add_argument("--one-thread-worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    data = OfflineDataset.collect(gym.make(ENV), 20_000, policy="ou", seed=args.seed, progress_bar=False)
    if args.one_thread_worker:  # a side-by-side process of threads_and_processes()
        print(json.dumps({"ms_per_step": cpu_step_ms(data, args.seed, args.cpu_steps)}))
        return
    result: dict[str, Any] = {
        "command": "python benchmarks/speed/update_speed.py", "torch_threads": torch.get_num_threads(),
        "cpus": len(os.sched_getaffinity(0)), "torch": torch.__version__,
        "fp32_matmul_peak_gflop_per_s": matmul_peak(torch.float32) / 1e9,
        "bf16_matmul_peak_gflop_per_s": matmul_peak(torch.bfloat16) / 1e9,
        "sizes": {"cpu": measure("cpu", data, args.seed, args.cpu_steps),
                  "paper": measure("paper", data, args.seed, args.paper_steps)},
        "cores": threads_and_processes(data, args.seed, args.cpu_steps)}
    write_json(RESULTS / "update_speed.json", result)
    text = markdown(result)
    write_text(RESULTS / "update_speed.md", text)
    print(text)


if __name__ == "__main__":
    main()
