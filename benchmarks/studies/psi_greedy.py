"""Does the USFA's actor find psi's best action? The maze's 20 goals by pi(s; w) and by argmax psi(s, a; w).w.

On the maze learning curve, psi's value reaches the far rooms' goals along the plain policy's own episodes while the
policy does not get there (``results/usfa_calibration/``, maze_80k), and keeping the actor near the data's
actions does not help (``results/maze_bc_branch/``). Two causes remain: the actor does not climb psi (TD3's
actor follows dQ/da from where it is and may stop at a local maximum), or psi itself values the wrong actions
off the data. This study tells them apart on saved checkpoints of the curve: at every step it acts by the
candidate action that maximises psi(s, a; w).w, the candidates being pi(s; w) and ``--candidates`` more: a share
``--uniform`` of them uniform actions, the others pi(s; w) plus Gaussian noise (``--sigma``, clipped to the action
bounds). Beside it, pi(s; w)
on the same goals and episodes. If the greedy agent reaches many more goals, the actor is what stops plain SC;
if it reaches as few, psi's values are wrong where the policy goes.

The tasks are inferred as the evaluation infers them (10,000 reward samples of each goal), the episodes are the
evaluation's (``evaluate_zero_shot``, the URLB start). Writes one json per checkpoint and setting under
``results/psi_greedy/`` and its README (one row each).

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/psi_greedy.py --model runs/maze_ckpt/sc_80k.zip
--dataset data/zero_shot/point_mass_maze_ou_200000-70b0da60`` (about 15 minutes per checkpoint on one core).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch
from checkpoint_study import add_checkpoint_arguments, commands_and_machines, load_checkpoint, provenance, save_row

from sb3_sc import SCTD3
from sb3_sc.common.io import write_text
from sb3_sc.evaluation import evaluate_zero_shot, infer_from_dataset
from sb3_sc.experiments.provenance import revision_label

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results" / "psi_greedy"
ENV = "SC/point_mass_maze-v0"
GOALS = tuple(f"goal_{i:02d}" for i in range(20))


class PsiGreedy:
    """Acts on [obs, w] by the candidate action of highest psi(s, a; w).w (module docstring)."""

    def __init__(self, model: SCTD3, candidates: int, sigma: float, uniform: float, seed: int) -> None:
        self.model, self.sigma = model, sigma
        self.n_uniform = round(uniform * candidates)
        self.n_noisy = candidates - self.n_uniform
        self.low, self.high = model.action_space.low, model.action_space.high
        self.rng = np.random.default_rng(seed)
        # per step, the share of envs whose best candidate was pi's own action / a uniform one
        self.chose: dict[str, list[float]] = {"own": [], "uniform": []}

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        n, dim = len(observation), self.model.obs_dim
        own = self.model.predict(observation, deterministic=True)[0]
        noise = self.rng.normal(0.0, self.sigma, (n, self.n_noisy, own.shape[1]))
        noisy = np.clip(own[:, None] + noise, self.low, self.high)
        uniform = self.rng.uniform(self.low, self.high, (n, self.n_uniform, own.shape[1]))
        actions = np.concatenate([own[:, None], noisy, uniform], 1).astype(np.float32)  # (n, K + 1, action_dim)
        k = actions.shape[1]
        rows = np.repeat(observation, k, 0)
        psi = self.model.successor_clusters(rows[:, :dim], task=rows[:, dim:], actions=actions.reshape(n * k, -1))
        # w as the networks take it: a centred w shifts every psi.w by one constant (psi sums to 1/(1 - gamma))
        values = (psi * rows[:, dim:]).sum(-1).reshape(n, k)
        best = values.argmax(1)
        self.chose["own"].append(float(np.mean(best == 0)))
        self.chose["uniform"].append(float(np.mean(best > self.n_noisy)))
        return actions[np.arange(n), best], state


@torch.no_grad()
def q_spread_and_error(model: SCTD3, task: torch.Tensor, batch: Any,
                       candidates: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per transition of ``batch`` under the tasks ``task`` (B, d): how far Q(s, a; w) = psi(s, a; w).w (the twins'
    mean) spreads over actions (max - min over the data's action and ``candidates`` uniform ones), and psi's own
    error in the same units, |Q(s, a_data; w) - y.w| with y Eq. (7)'s training target (the target heads at
    pi(s'; w) with TD3's smoothing noise, of the twin whose psi'.w is lower)."""
    usfa, n = model.policy.usfa, len(task)
    sw = torch.cat([batch.observations, task], -1)
    low, high = (torch.as_tensor(b, dtype=torch.float32, device=batch.actions.device)
                 for b in (model.action_space.low, model.action_space.high))
    uniform = low + (high - low) * torch.rand(candidates, *batch.actions.shape, device=batch.actions.device)
    actions = torch.cat([batch.actions[None], uniform])  # (K + 1, B, action_dim)
    q = usfa.q_values(sw.repeat(candidates + 1, 1), actions.reshape(-1, actions.shape[-1])).mean(0)
    q = q.reshape(candidates + 1, n)
    target = usfa.td_target(batch, task, model.policy.reward_features(batch.next_observations))
    return q.max(0).values - q.min(0).values, (q[0] - (target * task).sum(-1)).abs()


def action_gap(model: SCTD3, tasks: dict[str, np.ndarray], states: int, candidates: int) -> dict[str, float]:
    """:func:`q_spread_and_error` at ``states`` dataset transitions per goal task, averaged over states and goals."""
    spread, error = [], []
    for w in tasks.values():
        task = torch.as_tensor(w, dtype=torch.float32).expand(states, -1)
        goal_spread, goal_error = q_spread_and_error(model, task, model._sample_batch(states), candidates)
        spread.append(float(goal_spread.mean()))
        error.append(float(goal_error.mean()))
    return {"q_spread_over_actions": float(np.mean(spread)), "td_error": float(np.mean(error))}


def measure(model: SCTD3, episodes: int, greedy: PsiGreedy, seed: int) -> dict[str, Any]:
    """Goal success and return per agent over the 20 goals, and which candidates the greedy agent chose."""
    tasks = {goal: infer_from_dataset(model, goal, seed=seed) for goal in GOALS}
    agents = {"pi": evaluate_zero_shot(model, ENV, list(GOALS), n_episodes=episodes, seed=seed, conditions=tasks),
              "psi-greedy": evaluate_zero_shot(greedy, ENV, list(GOALS), n_episodes=episodes, seed=seed,
                                               conditions=tasks)}
    out: dict[str, Any] = {"gradient_steps": int(model._n_updates),
                           "kept_pi_action": float(np.mean(greedy.chose["own"])),
                           "chose_uniform": float(np.mean(greedy.chose["uniform"])),
                           **action_gap(model, tasks, 256, 64)}
    for name, results in agents.items():
        out[name] = {"success": float(np.mean([r["success"] for r in results.values()])),
                     "return": float(np.mean([r["return"] for r in results.values()])),
                     "goals": {goal: {"success": r["success"], "return": r["return"]} for goal, r in results.items()}}
    return out


def report(rows: dict[str, dict[str, Any]]) -> str:
    lines = ["# Does the USFA's actor find psi's best action? (the maze's 20 goals)", "",
             "psi-greedy: the candidate action of highest psi(s, a; w).w at every step (pi(s; w), pi(s; w) plus "
             "Gaussian noise, uniform actions; `benchmarks/studies/psi_greedy.py` says why). Success: the share of "
             "(goal, episode) pairs that reached the goal. Q's spread over actions and its TD error (`action_gap`): "
             "at 256 dataset transitions per goal, max - min of psi(s, a; w).w over the data's action and 64 uniform "
             "ones, and |Q - Eq. (7)'s target . w| at the data's action, in the same units.", "",
             "| checkpoint | gradient steps | candidates | uniform | sigma | episodes per goal | pi: success "
             "| pi: return | psi-greedy: success | psi-greedy: return | chose pi's action | chose a uniform one "
             "| Q's spread over actions | Q's TD error | commit |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for _, row in sorted(rows.items(), key=lambda item: (item[1]["gradient_steps"], item[0])):
        lines.append(f"| {row['checkpoint']} | {row['gradient_steps']:,} | {row['candidates']} | "
                     f"{100 * row['uniform']:.0f}% | {row['sigma']:g} | "
                     f"{row['episodes']} | {100 * row['pi']['success']:.0f}% | {row['pi']['return']:.1f} | "
                     f"{100 * row['psi-greedy']['success']:.0f}% | {row['psi-greedy']['return']:.1f} | "
                     f"{100 * row['kept_pi_action']:.0f}% | {100 * row['chose_uniform']:.0f}% | "
                     f"{row['q_spread_over_actions']:.2f} | {row['td_error']:.2f} | "
                     f"{revision_label(row['commit'])} |")
    return "\n".join(lines + commands_and_machines(rows)) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_checkpoint_arguments(parser)
    parser.add_argument("--candidates", type=int, default=64)
    parser.add_argument("--sigma", type=float, default=0.3, help="the noise around pi(s; w) of the noisy candidates")
    parser.add_argument("--uniform", type=float, default=0.5, help="the share of uniform candidates")
    parser.add_argument("--episodes", type=int, default=5, help="episodes per goal")
    args = parser.parse_args()
    if args.candidates < 1 or not 0.0 <= args.uniform <= 1.0:
        parser.error("--candidates must be at least 1 and --uniform a share in [0, 1]")
    model = load_checkpoint(args)  # its sampler draws action_gap's batches
    row = provenance("psi_greedy.py", args, f"--candidates {args.candidates} --uniform {args.uniform:g} --sigma "
                     f"{args.sigma:g} --episodes {args.episodes}")
    greedy = PsiGreedy(model, args.candidates, args.sigma, args.uniform, args.seed)
    row.update(candidates=args.candidates, uniform=args.uniform, sigma=args.sigma, episodes=args.episodes,
               **measure(model, args.episodes, greedy, args.seed))
    name = (f"{row['checkpoint']}-k{args.candidates}-u{args.uniform:g}-s{args.sigma:g}-e{args.episodes}"
            f"-seed{args.seed}")
    text = report(save_row(RESULTS, name, row))
    write_text(RESULTS / "README.md", text)
    print(text)


if __name__ == "__main__":
    main()
