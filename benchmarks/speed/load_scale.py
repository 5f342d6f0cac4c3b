"""Loading at paper scale: a generated 10M-transition quadruped-shaped dataset (ExORL layout, 10k
episode files), resident in memory (read into arrays, no memory mapping), through the phases of an
offline model: ``OfflineDataset.load``, ``SCTD3(..., dataset=)`` (its replay buffer views the rows),
1,000 gradient steps, and ``SCTD3.load`` of the saved model without a dataset. Wall time and peak
RSS of each, beside the size of the dataset's arrays (physics states included: they stay resident,
relabelling reads them).

The first three phases run in one fresh process, so each peak is that of everything up to it; the
model load runs in another. Writes ``results/load_scale/load_scale.{json,md}``. Run:
``OMP_NUM_THREADS=1 python benchmarks/speed/load_scale.py --seed 0`` (the generated folder, ~8 GB on disk,
is kept under ``data/bench/`` and reused).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parents[2] / "results" / "load_scale"
DOMAIN = "quadruped"
ENV = "SC/quadruped-v0"
STEPS = 1_000
# measured by this script at commit 795e9aa, where the model filled a second copy into SB3's ReplayBuffer
BEFORE = {"commit": "795e9aa", "array_gb": 8.25, "load_peak_rss_gb": 9.41, "model_peak_rss_gb": 16.36,
          "model_seconds": 19.4}


def generate(path: Path, transitions: int, episode_steps: int, seed: int) -> None:
    """Random walks of the quadruped's shapes (obs 78, action 12, physics 57), saved in ExORL layout."""
    import sc_envs
    from sb3_sc import OfflineDataset

    spec = sc_envs.DOMAINS[DOMAIN]
    rng = np.random.default_rng(seed)
    n_episodes = transitions // episode_steps
    rows = n_episodes * (episode_steps + 1)
    obs = np.empty((rows, spec.obs_dim), np.float32)
    physics = np.empty((rows, spec.state_dim), np.float64)
    for start in range(0, rows, episode_steps + 1):  # one episode at a time keeps the temporaries small
        sl = slice(start, start + episode_steps + 1)
        obs[sl] = np.cumsum(rng.normal(0, 0.05, (episode_steps + 1, spec.obs_dim)), 0)
        physics[sl] = np.cumsum(rng.normal(0, 0.05, (episode_steps + 1, spec.state_dim)), 0)
    actions = rng.uniform(-1, 1, (rows, spec.action_dim)).astype(np.float32)
    actions[:: episode_steps + 1] = 0.0
    data = OfflineDataset(obs, actions, np.ones(rows, np.float32), physics,
                          np.full(n_episodes, episode_steps), domain=DOMAIN)
    data.save(path, overwrite=True)


def train(path: Path, model_path: Path, seed: int) -> dict[str, Any]:
    """Load, build an SCTD3 model on the data, take ``STEPS`` gradient steps, save the model."""
    import gymnasium as gym

    from sb3_sc import SCTD3, OfflineDataset

    phases: dict[str, Any] = {}
    start = time.perf_counter()
    data = OfflineDataset.load(path)
    phases["load"] = measure(start)
    arrays = {name: getattr(data, f"{name}_rows").nbytes / 1e9
              for name in ("observation", "action", "physics", "discount", "reward")}
    start = time.perf_counter()
    model = SCTD3("MlpPolicy", gym.make(ENV), dataset=data, seed=seed)
    phases["model"] = measure(start)
    assert model.replay_buffer is not None
    shared = bool(np.shares_memory(model.replay_buffer.observations, data.observation_rows))
    start = time.perf_counter()
    model.learn(STEPS)
    phases["gradient_steps"] = measure(start)
    model.save(model_path)
    return {"transitions": len(data), "episodes": data.n_episodes, "array_gb": arrays,
            "buffer_views_rows": shared, "phases": phases}


def load_model(model_path: Path) -> dict[str, Any]:
    """``SCTD3.load`` without a dataset (evaluation): nothing of the data is read, no buffer built."""
    import gymnasium as gym

    from sb3_sc import SCTD3

    env = gym.make(ENV)
    start = time.perf_counter()
    model = SCTD3.load(model_path, env=env)
    buffer = model.replay_buffer
    return {**measure(start), "replay_buffer": None if buffer is None else type(buffer).__name__}


def measure(start: float) -> dict[str, float]:
    """Seconds since ``start``, this process's peak RSS so far and its RSS now (GB)."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return {"seconds": time.perf_counter() - start,
            "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9,
            "rss_gb": pages * resource.getpagesize() / 1e9}


def in_subprocess(phase: str, args: argparse.Namespace, model_path: Path) -> dict:
    cmd = [sys.executable, __file__, "--phase", phase, "--path", str(args.path), "--transitions",
           str(args.transitions), "--seed", str(args.seed), "--model", str(model_path)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def report(result: dict[str, Any]) -> str:
    arrays = sum(result["array_gb"].values())
    phases = result["phases"]
    rows = [("`OfflineDataset.load`", phases["load"]),
            ("+ `SCTD3(..., dataset=)` (replay buffer over the rows, sampler)", phases["model"]),
            (f"+ {STEPS:,} gradient steps (`learn`)", phases["gradient_steps"])]
    sizes = ", ".join(f"{k} {v:.2f}" for k, v in result["array_gb"].items())
    loaded = result["load_model"]
    return "\n".join([
        "# Loading at paper scale (quadruped shapes, ExORL layout)", "",
        f"`{result['command']}`: {result['transitions']:,} transitions in {result['episodes']:,} episode files, "
        f"resident in memory (no memory mapping). The dataset's arrays: {arrays:.2f} GB ({sizes}); the physics "
        "states count in them (they stay resident: relabelling reads them). One process runs the three phases "
        "in turn, so each peak RSS is that of everything up to it.", "",
        "| phase | seconds | peak RSS (GB) | RSS after (GB) | peak / arrays |", "|---|---:|---:|---:|---:|",
        *(f"| {name} | {p['seconds']:.1f} | {p['peak_rss_gb']:.2f} | {p['rss_gb']:.2f} | "
          f"{p['peak_rss_gb'] / arrays:.2f} |" for name, p in rows),
        f"| `SCTD3.load(path)` without a dataset (fresh process) | {loaded['seconds']:.1f} | "
        f"{loaded['peak_rss_gb']:.2f} | {loaded['rss_gb']:.2f} | {loaded['peak_rss_gb'] / arrays:.2f} |", "",
        f"The model's `replay_buffer` views the dataset's rows: {result['buffer_views_rows']}; after "
        f"`SCTD3.load` without a dataset, `replay_buffer` is {loaded['replay_buffer']}.",
        f"Before (commit {BEFORE['commit']}, a second copy in SB3's `ReplayBuffer`): load peaked at "
        f"{BEFORE['load_peak_rss_gb']:.2f} GB and load + model at {BEFORE['model_peak_rss_gb']:.2f} GB "
        f"({BEFORE['model_peak_rss_gb'] / BEFORE['array_gb']:.2f}x the arrays), the model's setup taking "
        f"{BEFORE['model_seconds']:.1f} s.",
    ]) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--transitions", type=int, default=10_000_000)
    parser.add_argument("--path", type=Path, default=Path("data/bench/quadruped_10M"))
    parser.add_argument("--phase", choices=["generate", "train", "load_model"], default=None, help=argparse.SUPPRESS)
    parser.add_argument("--model", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.phase == "generate":
        generate(args.path, args.transitions, 1000, args.seed)
        print(json.dumps({}))
        return
    if args.phase is not None:
        print(json.dumps(train(args.path, args.model, args.seed) if args.phase == "train" else load_model(args.model)))
        return

    from sb3_sc.common.io import write_json, write_text

    if not (args.path / "meta.json").exists():
        print(f"generating {args.transitions:,} transitions under {args.path} ...", flush=True)
        in_subprocess("generate", args, Path())
    with tempfile.TemporaryDirectory() as tmp:
        model_path = Path(tmp) / "model.zip"
        result = {"command": f"OMP_NUM_THREADS=1 python benchmarks/speed/load_scale.py --seed {args.seed}",
                  **in_subprocess("train", args, model_path)}
        result["load_model"] = in_subprocess("load_model", args, model_path)
    result["before"] = BEFORE
    write_json(RESULTS / "load_scale.json", result)
    text = report(result)
    write_text(RESULTS / "load_scale.md", text)
    print(text)


if __name__ == "__main__":
    main()
