"""Why FB trails a random policy on walker at the cpu budget: the reward's mean in its task vector.

FB's task inference is z_r = E_rho[r(s) B(s)] (Touati et al., 2023). For a reward with a large mean (walker's are
in [0, 1], mostly far from 0) that is mostly mean(r) E_rho[B]: a direction shared by every task. For a converged F
it changes nothing, since F(s, a, z)^T E_rho[B] is the successor measure's total mass, 1 / (1 - gamma) for every
(s, a); for an F still short of that it varies with the action, and the shared direction moves the greedy action.
Per seed of the zero-shot grid's ``fb`` job (its saved model; the grid must have run it), per task on the same
10,000 reward samples as the grid's evaluation:

- ``share_mean_direction``: |z . e| / |z| with e = E_rho[B] / |E_rho[B]|, how much of z is that shared direction;
- ``mass`` / ``mass_action_std``: F(s, a, z)^T E_rho[B] at the policy's action (mean over the samples' states;
  1 / (1 - gamma) when converged) and its standard deviation over uniform actions (0 when converged);
- the return from the env's reset with the reference z (``standard``, the grid's number) and with z inferred
  from the centred reward r - mean(r) (``centred``: the same optimal policy for an exact F, since a constant
  reward adds the same constant to every action's Q).

The centred z is a diagnostic, not the reference's FB: the grid keeps ``standard``. Writes
``results/fb_task_inference/<domain>.{json,md}`` after each seed.

Run: ``python benchmarks/studies/fb_task_inference.py --env SC/walker-v0 --seeds 0`` (evaluation only: 2 x 4 tasks x 10
episodes of 1,000 steps, a few minutes a seed on one core).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch

import sc_envs
from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.io import write_json, write_text
from sb3_sc.evaluation import evaluate_zero_shot
from sb3_sc.experiments.grid import make_jobs, prepare_datasets
from sb3_sc.experiments.provenance import git_revision
from sb3_sc.fb import FBTD3

RESULTS = Path(__file__).resolve().parents[2] / "results" / "fb_task_inference"
N_SAMPLES = 10_000  # the grid's reward samples per task
N_MASS_STATES = 1_000  # of the reward samples' states, where the mass is measured
N_ACTIONS = 16  # uniform actions per state for the mass's spread


@torch.no_grad()
def mass_statistics(model: FBTD3, states: np.ndarray, z: np.ndarray, seed: int) -> dict[str, float]:
    """F(s, a, z)^T E_rho[B] (the smaller twin, rho: ``states``) on the first :data:`N_MASS_STATES` of
    ``states``: its mean at a = pi(s, z) (``FBTD3.successor_mass``), and its standard deviation over
    :data:`N_ACTIONS` uniform actions, averaged over the states."""
    at_policy = model.successor_mass(states[:N_MASS_STATES], states, z)
    obs = model.as_states(states[:N_MASS_STATES])
    oz = torch.cat([obs, model._to_tensor(z).expand(len(obs), -1)], -1)
    mean_b = torch.as_tensor(model.backward(states).mean(0), device=model.device)
    g = torch.Generator(device=obs.device).manual_seed(seed)
    actions = torch.rand(N_ACTIONS, len(obs), model.action_space.shape[0], generator=g, device=obs.device) * 2 - 1
    spread = torch.stack([(model.critic(oz, a) @ mean_b).min(0).values for a in actions]).std(0)
    return {"mass": float(at_policy.mean()), "mass_action_std": float(spread.mean())}


def seed_row(model: FBTD3, env_id: str, tasks: list[str], episodes: int, seed: int) -> dict[str, Any]:
    """One seed's model: per task its diagnostics and its returns with the standard and the centred z."""
    data = model.dataset
    conditions: dict[str, dict[str, np.ndarray]] = {"standard": {}, "centred": {}}
    diagnostics = {}
    for task in tasks:
        next_obs, r = reward_samples(data, task, N_SAMPLES, seed)
        conditions["standard"][task] = model.infer_task(next_obs, r)
        conditions["centred"][task] = model.infer_task(next_obs, r - r.mean())
        raw, mean_b = model.infer_task(next_obs, r, normalize=False), model.backward(next_obs).mean(0)
        share = abs(float(raw @ mean_b)) / (float(np.linalg.norm(raw)) * float(np.linalg.norm(mean_b)) + 1e-12)
        diagnostics[task] = {"share_mean_direction": share, "reward_mean": float(r.mean()),
                             **mass_statistics(model, next_obs, conditions["standard"][task], seed)}
    returns = {variant: {task: r["return"] for task, r in evaluate_zero_shot(
        model, env_id, tasks, n_episodes=episodes, seed=seed, conditions=conds).items()}
        for variant, conds in conditions.items()}
    return {"returns": returns, "diagnostics": diagnostics}


def report(env_id: str, rows: dict[int, dict[str, Any]], tasks: list[str], gamma: float, command: str) -> str:
    """The markdown table: one row per seed and task."""
    lines = [f"# FB's task inference on {env_id}: the reward's mean in z (cpu preset)", "", f"`{command}`", "",
             "Per seed, the zero-shot grid's `fb` job. Returns from the env's reset with the reference z = "
             "E[r B] (`standard`, the grid's) and with z from the centred reward r - mean(r) (`centred`, a "
             f"diagnostic). mass: F(s, pi(s, z), z)^T E[B], {1 / (1 - gamma):.0f} = 1/(1-gamma) when F has "
             "converged; spread: its std over uniform actions (0 when converged); share: |cos(z, E[B])|.", "",
             "| seed | task | mean r | share | mass | spread | standard | centred |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for seed, row in sorted(rows.items()):
        for task in tasks:
            d, ret = row["diagnostics"][task], row["returns"]
            lines.append(f"| {seed} | {task} | {d['reward_mean']:.3f} | {d['share_mean_direction']:.2f} | "
                         f"{d['mass']:.1f} | {d['mass_action_std']:.2f} | {ret['standard'][task]:.1f} | "
                         f"{ret['centred'][task]:.1f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    """Find the grid's fb jobs (the cpu preset, no overrides, ``--episodes`` as the grid's), then measure each."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="SC/walker-v0")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--episodes", type=int, default=10, help="the grid's (part of its jobs' keys)")
    parser.add_argument("--grid-runs", type=Path, default=Path("runs/zero_shot"), help="the grid's --runs")
    parser.add_argument("--grid-data", type=Path, default=Path("data/zero_shot"), help="the grid's --data")
    args = parser.parse_args()
    domain = sc_envs.domain_of(args.env)
    tasks = list(sc_envs.tasks(domain))
    command = (f"python benchmarks/studies/fb_task_inference.py --env {args.env} "
               f"--seeds {' '.join(map(str, args.seeds))}")
    jobs = make_jobs([args.env], ["fb"], args.seeds, episodes=args.episodes)
    missing = [str(args.grid_runs / job.name / "model.zip") for job in jobs
               if not (args.grid_runs / job.name / "model.zip").exists()]
    if missing:
        raise SystemExit(f"no saved FB model at {', '.join(missing)}: run the grid's fb jobs first "
                         "(sb3-sc experiment zero-shot --algos fb ...)")
    (data,) = prepare_datasets(jobs[:1], args.grid_data).values()
    rows: dict[int, dict[str, Any]] = {}
    for job in jobs:
        model = FBTD3.load(args.grid_runs / job.name / "model.zip", dataset=data)
        rows[job.seed] = seed_row(model, args.env, tasks, args.episodes, job.seed)
        gamma = float(model.gamma)
        write_json(RESULTS / f"{domain}.json",
                   {"command": command, "env_id": args.env, "commit": git_revision(), "seeds": rows})
        write_text(RESULTS / f"{domain}.md", report(args.env, rows, tasks, gamma, command))
    print((RESULTS / f"{domain}.md").read_text())


if __name__ == "__main__":
    main()
