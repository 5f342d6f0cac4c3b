"""Where HalfCheetah's run reward is lost: in SC's reward features, or in learning the USFA's policy?

Question: results/reward_resolution shows that on HalfCheetah the minpath latent carries the torso's speed (10-NN
R^2 0.78) where SC's clusters keep 0.15, and SC gets a few percent of the oracle's gain over random. Two checks per
seed, on the suite's data (``foreign_envs.py``'s, collected again where absent) at its budget:

- ``sf_minpath``: SF+Minpath (``SCTD3(clustering=None)``: the latent itself is the reward feature, w its
  least-squares fit, Section 4.3), trained with ``--preset auto`` for the suite SC's gradient steps. Do finer
  features than the clusters let the zero-shot policy run?
- ``psi_greedy_sc``: SC's model acting by the candidate action of highest psi(s, a; w).w (pi(s; w) at 11 scales
  and 64 uniform actions) instead of pi(s; w). Better than SC: its actor misses psi's best action; as poor: psi
  values the wrong actions.
- ``td3_sc_reward`` / ``td3_sf_reward``: SB3 TD3 trained offline exactly as the suite's oracle, but on the reward
  that SC's (the suite's model) or SF's features express, phi(s') . w with w fitted on the evaluation's reward
  samples (Eq. 10 for SC). Near the oracle: the features keep enough of the reward and the USFA's policy learning
  loses it; near SC: the features lose it.

Every agent is evaluated exactly as the suite evaluates (its episodes, reset seeds and reward samples); SC, random
and the oracle are read from the suite's results of the same seed. ``lstsq R^2``: the held-out fit of the row's
reward by the latent (SF's features) on the evaluation's reward samples.

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/sf_minpath.py --seeds 1`` (about 45 min per seed and row on
one core; ``--rows`` picks rows). Writes ``results/sf_minpath/`` (one json per row and seed, README.md and a png).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from feature_oracle import feature_rewards
from foreign_envs import RESULTS as SUITE_RESULTS
from foreign_envs import ROOT, ROWS, Row, evaluation_seed, gain_share, offline_oracle, suite_dataset, trained

from sb3_sc import SCTD3, CostAwareSC, OfflineDataset, make_env, pipeline
from sb3_sc.common.datasets import reward_sample_indices, reward_samples
from sb3_sc.common.io import atomic_path, write_json, write_text
from sb3_sc.common.machine import describe_machine
from sb3_sc.evaluation import evaluate_on_env
from sb3_sc.experiments.provenance import git_revision, revision_label

RESULTS = ROOT / "results" / "sf_minpath"
RUNS = ROOT / "runs" / "sf_minpath"
STUDY_ROWS = ["halfcheetah_forward", "halfcheetah_backward"]
# the agents whose gain over random is reported -> their column in README.md
NAMES = {"sc": "SC", "psi_greedy_sc": "SC, argmax of psi.w", "sf_minpath": "SF+Minpath",
         "td3_sc_reward": "TD3 on SC's reward", "td3_sf_reward": "TD3 on SF's reward"}


def trained_sf(env_id: str, data: OfflineDataset, steps: int, seed: int) -> SCTD3:
    """SF+Minpath on ``data``: the suite's SC with ``clustering=None``, the same preset and gradient steps."""
    out = RUNS / f"{env_id}-seed{seed}"
    if (out / "model.zip").is_file():
        return SCTD3.load(out / "model.zip", dataset=data, device="cpu")
    return pipeline.train(env_id, data, out, preset="auto", steps=steps, seed=seed, device="cpu", clustering=None)


def held_out_fit(model: SCTD3, data: OfflineDataset, reward: Any, seed: int) -> float:
    """R^2 of the model's fit of ``reward`` (its ``infer_task``, unnormalised) on a quarter of the evaluation's reward
    samples, fitted on the other three quarters."""
    next_obs, rewards = reward_samples(data, reward, seed=evaluation_seed(seed))
    cut = 3 * len(rewards) // 4
    w = model.infer_task(next_obs[:cut], rewards[:cut], normalize=False)
    residual = rewards[cut:] - model.features(next_obs[cut:]) @ w
    return float(1.0 - np.mean(residual ** 2) / np.var(rewards[cut:]))


def td3_on_features(model: SCTD3, data: OfflineDataset, row: Row, out: Path, seed: int) -> Any:
    """The suite's oracle trained on the reward that ``model``'s features express instead of the true one:
    phi(s') . w for every transition, w fitted (unnormalised) on the evaluation's reward samples."""
    expressed, _ = feature_rewards(model, row.reward, evaluation_seed(seed))
    return offline_oracle(row.env_id, data, expressed, out, seed, tiny=False)


def psi_greedy(model: SCTD3, data: OfflineDataset, row: Row, seed: int) -> CostAwareSC:
    """argmax over candidate actions (pi(s; w) at 11 scales, 64 uniform) of psi(s, a; w).w: a ``CostAwareSC``
    whose cost is zero, w inferred from the evaluation's reward samples. Above pi: the actor misses psi's best
    action; as low: psi values the wrong actions."""
    idx = reward_sample_indices(len(data), seed=evaluation_seed(seed))
    agent = CostAwareSC(model, seed=evaluation_seed(seed))
    agent.set_reward(data.next_observations[idx], data.relabel(row.reward)[idx], data.actions[idx])
    agent.cost = 0.0
    return agent


def run_seed(seed: int, rows: list[str]) -> None:
    """Train one SF+Minpath per env of ``rows`` and score it, SC's and SF's TD3 controls on each row."""
    revision = git_revision()
    for name in rows:
        row = ROWS[name]
        suite_path = SUITE_RESULTS / f"{name}-seed{seed}.json"
        if not suite_path.is_file():
            raise SystemExit(f"no suite result {suite_path}: run foreign_envs.py run --rows {name} --seeds {seed}")
        suite = json.loads(suite_path.read_text())
        data = suite_dataset(row, seed, tiny=False)
        model = trained_sf(row.env_id, data, suite["gradient_steps"], seed)
        sc, _ = trained(row, seed, tiny=False)  # the suite's SC (trained again where its folder is gone)

        def evaluate(agent: Any, row: Row = row, episodes: int = len(suite["agents"]["sc"]["returns"])) -> Any:
            return evaluate_on_env(agent, lambda: make_env(row.env_id), reward_of=row.reward, n_episodes=episodes,
                                   seed=evaluation_seed(seed))

        agents = {key: suite["agents"][key] for key in ("sc", "random", "oracle")}
        agents["sf_minpath"] = evaluate(model)
        agents["psi_greedy_sc"] = evaluate(psi_greedy(sc, data, row, seed))
        for key, features in {"td3_sc_reward": sc, "td3_sf_reward": model}.items():
            out = RUNS / f"{row.env_id}-seed{seed}" / f"{key}_{name}"
            agents[key] = evaluate(td3_on_features(features, data, row, out, seed))
        write_json(RESULTS / f"{name}-seed{seed}.json", {
            "row": name, "seed": seed, "commit": revision, "machine": describe_machine(),
            "suite_commit": suite["commit"], "gradient_steps": int(model.num_timesteps),
            "lstsq_r2": held_out_fit(model, data, row.reward, seed), "agents": agents,
            "gain": {key: gain_share(agents, key) for key in NAMES}})
        print(name, seed, {key: round(a["return"], 1) for key, a in agents.items()}, flush=True)


def plot(path: Path) -> None:
    """Gain over random per agent, one bar per job (row and seed) whose oracle beats random."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    jobs = [json.loads(p.read_text()) for p in sorted(RESULTS.glob("*-seed*.json"))]
    jobs = [r for r in jobs if r["agents"]["oracle"]["return"] > r["agents"]["random"]["return"] + 100]
    fig, ax = plt.subplots(figsize=(6, 3))
    width = 0.8 / max(len(jobs), 1)
    for j, r in enumerate(jobs):
        gains = [r["gain"].get(key) or 0.0 for key in NAMES]
        ax.bar(np.arange(len(NAMES)) + j * width, gains, width, label=f"{r['row']} seed {r['seed']}")
    ax.axhline(0.6, color="k", ls="--", lw=0.8, label="the suite's target")
    ax.set_xticks(np.arange(len(NAMES)) + 0.4 - width / 2, list(NAMES.values()), fontsize=8)
    ax.set_ylabel("share of the oracle's gain")
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def report() -> str:
    """README.md: the question, the table (one line per row and seed), the figure and the command."""
    lines = ["# Where HalfCheetah's run reward is lost: SC's features or its policy learning", "",
             "Question and method: the docstring of `benchmarks/studies/sf_minpath.py`. SC, random and the oracle "
             "come from results/foreign_envs (the same data, seed and evaluation). Returns, then the gain over random, "
             "(agent - random) / (oracle - random), in brackets; the suite's target is 0.6.", "",
             "| row | seed | random | oracle | " + " | ".join(NAMES.values()) + " | lstsq R^2 |",
             "|---|---:|---:|---:|" + "---:|" * len(NAMES) + "---:|"]
    revisions = set()
    for path in sorted(RESULTS.glob("*-seed*.json")):
        r = json.loads(path.read_text())
        a, g = r["agents"], r["gain"]
        cells = [f"{a[key]['return']:.1f}" + ("" if g.get(key) is None else f" ({g[key]:.2f})") if key in a else "-"
                 for key in NAMES]
        lines.append(f"| {r['row']} | {r['seed']} | {a['random']['return']:.1f} | {a['oracle']['return']:.1f} | "
                     + " | ".join(cells) + f" | {r['lstsq_r2']:.2f} |")
        revisions.add(f"{revision_label(r['commit'])} ({r['machine']['cpu']})")
    lines += ["", "No gain in brackets where the oracle is below random (no gain to share). The figure leaves out the "
              "jobs whose oracle beats random by less than 100 (HalfCheetah run backward).", "",
              "![gain per agent](sf_minpath.png)", "",
              "`OMP_NUM_THREADS=1 python benchmarks/studies/sf_minpath.py --seeds K [--rows ROW ...]`", "",
              "Commits and machines: " + ", ".join(sorted(revisions)) + ".", ""]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--rows", nargs="+", default=STUDY_ROWS, choices=STUDY_ROWS)
    args = parser.parse_args()
    for seed in args.seeds:
        run_seed(seed, args.rows)
    plot(RESULTS / "sf_minpath.png")
    write_text(RESULTS / "README.md", report())
    print((RESULTS / "README.md").read_text())


if __name__ == "__main__":
    main()
