"""SF on SC's own minpath latent, on the foreign-env rows whose reward SC's clusters cut: HalfCheetah's run rows.

Question: results/reward_resolution shows that on HalfCheetah the minpath latent carries the torso's speed (10-NN
R^2 0.78) where SC's clusters keep 0.15. Does SF+Minpath (``SCTD3(clustering=None)``: the latent itself is the
reward feature and w its least-squares fit, Section 4.3), trained on the suite's data at the suite's budget, reach
the foreign-env issue's target, 60% of the oracle's gain over random?

Per seed: SF+Minpath trained on the suite's dataset of the row's env (collected again where absent), with
``--preset auto`` and the same gradient steps as the suite's SC, then evaluated exactly as the suite evaluates (its
episodes, reset seeds and reward samples) on each row of that env. SC, random and the oracle are read from the
suite's results of the same seed. ``lstsq R^2`` is the held-out fit of the row's reward by the latent (the SF's
reward features) on the evaluation's reward samples.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/sf_minpath.py --seeds 0`` (about 45 min per seed on one core).
Writes ``results/sf_minpath/`` (one json per row and seed, README.md).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
from foreign_envs import RESULTS as SUITE_RESULTS
from foreign_envs import ROOT, ROWS, evaluation_seed, gain_share, suite_dataset

from sb3_sc import SCTD3, OfflineDataset, make_env, pipeline
from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import describe_machine
from sb3_sc.evaluation import evaluate_on_env
from sb3_sc.experiments.provenance import git_revision, revision_label

RESULTS = ROOT / "results" / "sf_minpath"
RUNS = ROOT / "runs" / "sf_minpath"
STUDY_ROWS = ("halfcheetah_forward", "halfcheetah_backward")


def trained_sf(env_id: str, data: OfflineDataset, steps: int, seed: int) -> SCTD3:
    """SF+Minpath on ``data``: the suite's SC with ``clustering=None``, the same preset and gradient steps."""
    out = RUNS / f"{env_id}-seed{seed}"
    if (out / "model.zip").is_file():
        return SCTD3.load(out / "model.zip", dataset=data, device="cpu")
    return pipeline.train(env_id, data, out, preset="auto", steps=steps, seed=seed, device="cpu", clustering=None)


def held_out_fit(model: SCTD3, data: OfflineDataset, reward: Any, seed: int) -> float:
    """R^2 of the latent's least-squares fit of ``reward`` on a quarter of the evaluation's reward samples, fitted
    on the other three quarters."""
    next_obs, rewards = reward_samples(data, reward, seed=evaluation_seed(seed))
    cut = 3 * len(rewards) // 4
    phi = model.latent(next_obs)
    w = np.linalg.lstsq(phi[:cut], rewards[:cut], rcond=None)[0]
    residual = rewards[cut:] - phi[cut:] @ w
    return float(1.0 - np.mean(residual ** 2) / np.var(rewards[cut:]))


def run_seed(seed: int) -> None:
    """Train one SF+Minpath per env of :data:`STUDY_ROWS` and score it on each of its rows."""
    revision = git_revision()
    for name in STUDY_ROWS:
        row = ROWS[name]
        suite_path = SUITE_RESULTS / f"{name}-seed{seed}.json"
        if not suite_path.is_file():
            raise SystemExit(f"no suite result {suite_path}: run foreign_envs.py run --rows {name} --seeds {seed}")
        suite = json.loads(suite_path.read_text())
        data = suite_dataset(row, seed, tiny=False)
        model = trained_sf(row.env_id, data, suite["gradient_steps"], seed)
        sf = evaluate_on_env(model, lambda env_id=row.env_id: make_env(env_id), reward_of=row.reward,
                             n_episodes=len(suite["agents"]["sc"]["returns"]), seed=evaluation_seed(seed))
        agents = {key: suite["agents"][key] for key in ("sc", "random", "oracle")}
        agents["sf_minpath"] = sf
        write_json(RESULTS / f"{name}-seed{seed}.json", {
            "row": name, "seed": seed, "commit": revision, "machine": describe_machine(),
            "suite_commit": suite["commit"], "gradient_steps": int(model.num_timesteps),
            "lstsq_r2": held_out_fit(model, data, row.reward, seed), "agents": agents,
            "gain": {key: gain_share(agents, key) for key in ("sc", "sf_minpath")}})
        print(name, seed, {key: round(a["return"], 1) for key, a in agents.items()}, flush=True)


def report() -> str:
    """README.md: the question, the table (one line per row and seed) and the command."""
    lines = ["# SF on SC's minpath latent, where SC's clusters cut the reward", "",
             "Question and method: the docstring of `benchmarks/studies/sf_minpath.py`. SC, random and oracle come "
             "from results/foreign_envs (the same data, seed and evaluation). Gain: (agent - random) / (oracle - "
             "random); the target is 0.6.", "",
             "| row | seed | SC | SF+Minpath | random | oracle | SC gain | SF+Minpath gain | lstsq R^2 |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    revisions = set()
    for path in sorted(RESULTS.glob("*-seed*.json")):
        r = json.loads(path.read_text())
        a, g = r["agents"], r["gain"]
        gains = ["-" if g[key] is None else f"{g[key]:.2f}" for key in ("sc", "sf_minpath")]
        lines.append(f"| {r['row']} | {r['seed']} | {a['sc']['return']:.1f} | {a['sf_minpath']['return']:.1f} | "
                     f"{a['random']['return']:.1f} | {a['oracle']['return']:.1f} | {gains[0]} | {gains[1]} | "
                     f"{r['lstsq_r2']:.2f} |")
        revisions.add(f"{revision_label(r['commit'])} ({r['machine']['cpu']})")
    lines += ["", "A gain is `-` where the oracle is below random (no gain to share).", "",
              "`OMP_NUM_THREADS=1 python benchmarks/studies/sf_minpath.py --seeds K`", "",
              "Commits and machines: " + ", ".join(sorted(revisions)) + ".", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = parser.parse_args()
    for seed in args.seeds:
        run_seed(seed)
    write_text(RESULTS / "README.md", report())
    print((RESULTS / "README.md").read_text())


if __name__ == "__main__":
    main()
