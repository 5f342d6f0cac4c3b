"""Loading at paper scale: a generated 10M-transition quadruped-shaped dataset (ExORL layout, 10k
episode files) read with ``OfflineDataset.load``, then handed to an SCTD3 model; wall time and peak
memory of each, beside the size of the dataset's arrays.

Each phase runs in a fresh process so that its peak RSS is its own. Writes
``results/load_scale.{json,md}``. Run: ``python benchmarks/load_scale.py --seed 0`` (the generated
folder, ~8 GB on disk, is kept under ``data/bench/`` and reused).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "results"
DOMAIN = "quadruped"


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


def load(path: Path) -> dict[str, float]:
    from sb3_sc import OfflineDataset

    start = time.perf_counter()
    data = OfflineDataset.load(path)
    seconds = time.perf_counter() - start
    arrays = sum(a.nbytes for a in (data.observation_rows, data.action_rows, data.physics_rows,
                                    data.discount_rows, data.reward_rows))
    return {"transitions": len(data), "episodes": data.n_episodes, "seconds": seconds,
            "array_gb": arrays / 1e9, "peak_rss_gb": peak_rss_gb()}


def model_setup(path: Path) -> dict[str, float]:
    """Load, then build an SCTD3 model on it (SB3 replay buffer filled, sampler over the rows)."""
    import gymnasium as gym

    from sb3_sc import SCTD3, OfflineDataset

    data = OfflineDataset.load(path)
    start = time.perf_counter()
    SCTD3("MlpPolicy", gym.make("SC/quadruped-v0"), dataset=data, seed=0)
    return {"seconds": time.perf_counter() - start, "peak_rss_gb": peak_rss_gb()}


def peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def in_subprocess(phase: str, args: argparse.Namespace) -> dict:
    cmd = [sys.executable, __file__, "--phase", phase, "--path", str(args.path), "--transitions",
           str(args.transitions), "--seed", str(args.seed)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--transitions", type=int, default=10_000_000)
    parser.add_argument("--path", type=Path, default=Path("data/bench/quadruped_10M"))
    parser.add_argument("--phase", choices=["generate", "load", "model"], default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.phase == "generate":
        generate(args.path, args.transitions, 1000, args.seed)
        print(json.dumps({}))
        return
    if args.phase is not None:
        print(json.dumps(load(args.path) if args.phase == "load" else model_setup(args.path)))
        return

    from sb3_sc.common.io import write_json, write_text

    if not (args.path / "meta.json").exists():
        print(f"generating {args.transitions:,} transitions under {args.path} ...", flush=True)
        in_subprocess("generate", args)
    loaded = in_subprocess("load", args)
    model = in_subprocess("model", args)
    result = {"command": f"python benchmarks/load_scale.py --seed {args.seed}", "load": loaded, "model_setup": model,
              "peak_over_arrays": loaded["peak_rss_gb"] / loaded["array_gb"]}
    write_json(RESULTS / "load_scale.json", result)
    text = "\n".join([
        "# Loading at paper scale (quadruped shapes, ExORL layout)", "",
        f"`{result['command']}`: {loaded['transitions']:,} transitions in {loaded['episodes']:,} episode files.", "",
        "| phase | seconds | peak RSS (GB) | dataset arrays (GB) | peak / arrays |", "|---|---:|---:|---:|---:|",
        f"| `OfflineDataset.load` | {loaded['seconds']:.1f} | {loaded['peak_rss_gb']:.2f} | {loaded['array_gb']:.2f} | "
        f"{result['peak_over_arrays']:.2f} |",
        f"| load + `SCTD3(..., dataset=)` (replay buffer, sampler) | {model['seconds']:.1f} (setup only) | "
        f"{model['peak_rss_gb']:.2f} | {loaded['array_gb']:.2f} | {model['peak_rss_gb'] / loaded['array_gb']:.2f} |",
    ]) + "\n"
    write_text(RESULTS / "load_scale.md", text)
    print(text)


if __name__ == "__main__":
    main()
