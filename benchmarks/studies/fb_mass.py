"""Why FB's successor mass F^T E[B] is negative on the walker learning curve, where a converged one is 1/(1-gamma).

Reads the FB checkpoint of a learning curve (``learning_curves.py run walker-fb``, under
``runs/learning_curves/walker-fb-seed<N>/checkpoint``, ``--runs``) and measures, on a batch of the curve's data
(next states rho, random tasks z on the sphere of radius sqrt(d)):

- whether the mass is measurable at all: the projection of the constant 1 on span(B),
  E[B]^T E[B B^T]^-1 E[B] (1 when the constant is in the span, the mass then F^T E[B]);
- the successor measure's density M = F B^T on the transition's own next state (the diagonal) and on
  independent states (off the diagonal), whose mean is the mass;
- the target's twin minimum (BASELINES.md: an elementwise min of the two B x B target matrices): its bias
  per bootstrap step, mean((T1 + T2) / 2 - min(T1, T2)) off the diagonal, and the fixed point's shift that
  such a bias per step gives, -gamma * bias / (1 - gamma).

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/fb_mass.py --seed 0`` (a minute). Writes
``results/learning_curves/fb_mass.{json,md}``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch
from learning_curves import CURVES, PRESET, ROOT, Trainer, run_name

from sb3_sc import pipeline
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.networks import smoothed_action
from sb3_sc.experiments.grid import dataset_folder, dataset_spec
from sb3_sc.experiments.provenance import git_revision

RESULTS = ROOT / "results" / "learning_curves"


@torch.no_grad()
def measure(fb: Any, next_observations: np.ndarray, observations: np.ndarray, actions: np.ndarray,
            seed: int) -> dict[str, float]:
    """The mass's parts on one batch (see the module docstring)."""
    torch.manual_seed(seed)
    s, s2 = fb.as_states(observations), fb.as_states(next_observations)
    backward = fb.policy.backward_net(s2)
    mean_b = backward.mean(0)
    projection = torch.linalg.solve(backward.T @ backward / len(backward), mean_b)
    z = torch.randn(len(s), fb.z_dim)
    z = z / z.norm(dim=-1, keepdim=True) * fb.z_dim ** 0.5
    m = fb.critic(torch.cat([s, z], -1), torch.as_tensor(actions, dtype=torch.float32))[0] @ backward.T
    off = ~torch.eye(len(s), dtype=torch.bool)
    next_sz = torch.cat([s2, z], -1)
    next_actions = smoothed_action(fb.actor(next_sz), fb.target_policy_noise, fb.target_noise_clip)
    twins = fb.policy.critic_target(next_sz, next_actions) @ fb.policy.backward_target(s2).T  # (2, n, n)
    bias = float(((twins[0] + twins[1]) / 2 - torch.min(twins[0], twins[1]))[off].mean())
    return {"projection_of_1": float(mean_b @ projection), "density_own_next_state": float(m.diagonal().mean()),
            "mass": float(m[off].mean()), "twin_gap_std": float((twins[0] - twins[1])[off].std()),
            "twin_min_bias_per_step": bias, "implied_shift": -fb.gamma * bias / (1 - fb.gamma),
            "converged_mass": 1 / (1 - fb.gamma)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="the learning curve's seed (and the batch's)")
    parser.add_argument("--batch", type=int, default=4096, help="transitions measured")
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "zero_shot", help="the curves' dataset folders")
    parser.add_argument("--runs", type=Path, default=ROOT / "runs" / "learning_curves", help="the curves' run folders")
    args = parser.parse_args()
    curve = CURVES["walker-fb"]
    spec = dataset_spec(curve.env_id, PRESET, {})
    folder = dataset_folder(args.data, curve.env_id, spec)
    if not folder.is_dir():
        raise SystemExit(f"{folder}: no dataset there; run `learning_curves.py run walker-fb` first (it collects it)")
    data = pipeline.dataset_for(curve.env_id, {"dataset": spec}, folder, spec["seed"])
    run = args.runs / run_name("walker-fb", args.seed)
    trainer = Trainer(curve, data, args.seed, run / "checkpoint", run / "logs", curve.overrides)
    if not trainer.load():
        raise SystemExit(f"{run / 'checkpoint'}: no checkpoint (a curve that finished removes its own)")
    idx = np.random.default_rng(args.seed).choice(len(data), size=min(args.batch, len(data)), replace=False)
    parts = measure(trainer.models["fb"], data.next_observations[idx], data.observations[idx], data.actions[idx],
                    args.seed)
    command = f"python benchmarks/studies/fb_mass.py --seed {args.seed} --batch {args.batch}"
    record = {"command": command, "commit": git_revision(), "step": trainer.step, "dataset": data.digest(), **parts}
    write_json(RESULTS / "fb_mass.json", record)
    lines = [f"# {__doc__.splitlines()[0]}", "", f"`{command}`: walker-fb seed {args.seed} at {trainer.step:,} "
             f"gradient steps, {len(idx):,} transitions.", "", "| quantity | value |", "|---|---:|"]
    lines += [f"| {name.replace('_', ' ')} | {value:.2f} |" for name, value in parts.items()]
    write_text(RESULTS / "fb_mass.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
