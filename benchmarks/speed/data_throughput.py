"""Data throughput: collection steps/s per env, relabel transitions/s per domain, 1M-maze load time.

Writes ``results/data_throughput/data_throughput.{json,md}``. Run:
``python benchmarks/speed/data_throughput.py --seed 0``.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sb3_sc  # noqa: F401  (registers the SC/* ids)
import sc_envs
from sb3_sc import OfflineDataset
from sb3_sc.common.io import write_json, write_text

RESULTS = Path(__file__).resolve().parents[2] / "results" / "data_throughput"


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def collection_speed(steps: int, seed: int) -> dict[str, float]:
    out = {}
    for spec in sc_envs.DOMAINS.values():
        env = gym.make(spec.env_id)
        _, seconds = timed(lambda env=env: OfflineDataset.collect(env, steps, seed=seed, progress_bar=False))
        env.close()
        out[spec.env_id] = steps / seconds
        print(f"collect {spec.env_id}: {out[spec.env_id]:,.0f} steps/s")
    return out


def relabel_speed(seed: int) -> dict[str, float]:
    out = {}
    for domain, n in (("point_mass_maze", 1_000_000), ("walker", 20_000), ("cheetah", 20_000), ("quadruped", 20_000)):
        env = gym.make(sc_envs.env_id(domain))
        data = OfflineDataset.collect(env, min(n, 5_000), seed=seed, progress_bar=False)
        env.close()
        states = np.resize(data.physics, (n, data.physics.shape[1]))  # tile real states up to n
        fn = sc_envs.reward_fn(domain, sc_envs.tasks(domain)[0])
        fn(states[:100])  # warm-up (model build)
        _, seconds = timed(lambda fn=fn, states=states: fn(states))
        out[domain] = n / seconds
        print(f"relabel {domain}: {out[domain]:,.0f} transitions/s")
    return out


def load_time(root: Path, seed: int) -> dict[str, float]:
    path = root / "maze_1m"
    if not (path / "meta.json").exists():
        env = gym.make("SC/point_mass_maze-v0")
        OfflineDataset.collect(env, 1_000_000, policy="ou", seed=seed).save(path, overwrite=True)
    data, load_s = timed(lambda: OfflineDataset.load(path))
    buffer, fill_s = timed(lambda: data.to_replay_buffer())
    assert buffer.size() == 1_000_000
    print(f"load 1M maze: {load_s:.2f} s from disk + {fill_s:.2f} s into an SB3 ReplayBuffer")
    return {"load_s": load_s, "fill_s": fill_s, "total_s": load_s + fill_s}


def markdown(result: dict) -> str:
    lines = [
        "# Data throughput",
        "",
        f"`{result['command']}` on {result['machine']} ({result['cpus']} CPUs).",
        "",
        "| env | collection steps/s (random policy) |",
        "|---|---:|",
        *[f"| {k} | {v:,.0f} |" for k, v in result["collect_steps_per_s"].items()],
        "",
        "| domain | relabel transitions/s |",
        "|---|---:|",
        *[f"| {k} | {v:,.0f} |" for k, v in result["relabel_per_s"].items()],
        "",
        f"1M-transition maze dataset (1000 ExORL episode files): load {result['load_1m_maze']['load_s']:.2f} s, "
        f"SB3 ReplayBuffer fill {result['load_1m_maze']['fill_s']:.2f} s, "
        f"total **{result['load_1m_maze']['total_s']:.2f} s** (target < 5 s).",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--collect-steps", type=int, default=5_000)
    parser.add_argument("--data-root", type=Path, default=Path("data/bench"))
    args = parser.parse_args()
    result = {
        "command": (f"python benchmarks/speed/data_throughput.py --seed {args.seed} "
                    f"--collect-steps {args.collect_steps}"),
        "machine": platform.processor() or platform.machine(),
        "cpus": len(__import__("os").sched_getaffinity(0)),
        "collect_steps_per_s": collection_speed(args.collect_steps, args.seed),
        "relabel_per_s": relabel_speed(args.seed),
        "load_1m_maze": load_time(args.data_root, args.seed),
    }
    write_json(RESULTS / "data_throughput.json", result)
    write_text(RESULTS / "data_throughput.md", markdown(result))
    print(markdown(result))


if __name__ == "__main__":
    main()
