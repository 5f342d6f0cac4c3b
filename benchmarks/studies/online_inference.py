"""How fast online task inference (ZeroShotWrapper without samples) reaches the offline answer on the maze goals.

For each of the 20 evaluation goals of SC/point_mass_maze-v0, the offline w is Eq. (10) on
``--n-reward-samples`` relabelled dataset transitions (``ZeroShotWrapper(samples=...)``, as zero-shot
evaluation infers it). The online wrapper starts from w = 0 and, acting with its current w, updates
the per-cluster reward means after every env step, carrying them over ``--episodes`` episodes. Per
step it records the cosine and the relative error ||w_t - w|| / ||w|| to the offline w, and whether
both point at the same cluster (argmax); per episode the return, beside the return of the fixed
offline w on the same episode seeds.

Episodes start from the URLB start (top-left room, the evaluation standard) and, as a second
condition, anywhere in the free space (``reset="uniform"``: the agent sees more of the maze while
the rewards are still unknown). The goal reward is sparse (tolerance margin 0.03 around the
goal), so online w stays 0 until an episode first comes near the goal.

Run: ``OMP_NUM_THREADS=1 nice -n 5 python benchmarks/studies/online_inference.py --seed 0``. Without
``--model`` on disk it first trains one at the cpu preset (``--train-steps``, dataset collected as
the preset says). Writes ``results/online_inference/online_inference.{json,md,png}`` (``--out``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import sc_envs
from sb3_sc import SCTD3, HierarchicalSC, OfflineDataset, ZeroShotWrapper
from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.io import write_json, write_text

ENV_ID = "SC/point_mass_maze-v0"
COSINES = (0.9, 0.99)
SOLVED = 100.0  # an episode return above this: the agent reached its goal and stayed a while
REWARD_SEEN = 1e-3  # a goal's Gaussian tolerance reward is > 0 everywhere (1e-30 far away): "reward" means >= this


def load_model(model_path: Path, dataset_path: Path, train_steps: int | None, seed: int) -> SCTD3:
    """The model at ``model_path`` with its dataset, trained there (cpu preset) first if it is missing."""
    if model_path.exists():
        return SCTD3.load(model_path, dataset=OfflineDataset.load(dataset_path))
    from sb3_sc.pipeline import dataset_for, train
    from sb3_sc.zoo import load_preset

    data = dataset_for(ENV_ID, load_preset(ENV_ID, "cpu"), dataset_path, seed)
    model = train(ENV_ID, data, model_path.parent, "cpu", steps=train_steps, seed=seed)
    if model_path.name != "model.zip":
        model.save(model_path)
    return model


Act = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (observations, episode starts) -> actions, one row per env


def run_episodes(envs: list[ZeroShotWrapper], act: Act, n_episodes: int, seed: int, reset: str,
                 offline: np.ndarray, tasks: list[str]) -> list[dict[str, Any]]:
    """``n_episodes`` episodes in every env, in lockstep (``act`` gives every env's action at once; episode ``i``
    of every env has seed ``seed + i``). Per env: the returns and, per step, how its task compares with
    ``offline`` (one offline w per env)."""
    n, steps = len(envs), sc_envs.DOMAINS["point_mass_maze"].episode_steps
    returns = np.zeros((n, n_episodes))
    reached = np.zeros((n, n_episodes), dtype=bool)
    success = [sc_envs.success_fn("point_mass_maze", task) for task in tasks]
    cosine, rel_error = np.zeros((n, n_episodes * steps)), np.zeros((n, n_episodes * steps))
    same_argmax = np.zeros((n, n_episodes * steps), dtype=bool)
    first_reward = np.full(n, -1)
    off_norm = np.linalg.norm(offline, axis=1)
    for episode in range(n_episodes):
        obs = np.stack([env.reset(seed=seed + episode, options={"reset": reset})[0] for env in envs])
        for t in range(steps):  # the maze has no terminal state: every episode lasts ``steps``
            actions = act(obs, np.full(n, t == 0))
            k = episode * steps + t
            for i, env in enumerate(envs):
                obs[i], reward, _, truncated, info = env.step(actions[i])
                returns[i, episode] += float(reward)
                reached[i, episode] |= bool(success[i](info["physics"][None])[0])
                if first_reward[i] < 0 and float(reward) >= REWARD_SEEN:
                    first_reward[i] = k + 1
                w = env.task
                norm = float(np.linalg.norm(w))
                cosine[i, k] = float(w @ offline[i]) / (norm * off_norm[i]) if norm > 0 else 0.0
                rel_error[i, k] = float(np.linalg.norm(w - offline[i]) / off_norm[i])
                same_argmax[i, k] = norm > 0 and int(np.argmax(w)) == int(np.argmax(offline[i]))
            assert truncated == (t == steps - 1)
            if (k + 1) % 250 == 0:
                print(f"  {reset} episode {episode + 1}/{n_episodes}, step {t + 1}: CPU {time.process_time():.0f} s, "
                      f"{time.strftime('%H:%M:%S')}",
                      flush=True)
    return [{"returns": returns[i].tolist(), "reached": reached[i].tolist(),
             "first_reward_step": None if first_reward[i] < 0 else int(first_reward[i]),
             "cosine": cosine[i], "rel_error": rel_error[i], "same_argmax": same_argmax[i]} for i in range(n)]


def first_step_from(flags: np.ndarray) -> int | None:
    """First step (1-based) from which ``flags`` holds until the end; None if it does not hold at the end."""
    if len(flags) == 0 or not flags[-1]:
        return None
    failing = np.flatnonzero(~flags)
    return 1 if len(failing) == 0 else int(failing[-1]) + 2


def measure(model: SCTD3, data: OfflineDataset, args: argparse.Namespace, reset: str,
            n_episodes: int) -> dict[str, dict[str, Any]]:
    """Offline and online inference for every goal task, from one reset mode: all envs in lockstep."""
    agent: SCTD3 | HierarchicalSC = model if args.agent == "sc" else HierarchicalSC(model, mode="plan",
                                                                                     seed=args.seed)
    fixed = [ZeroShotWrapper(gym.make(ENV_ID, task=task), agent,
                             samples=reward_samples(data, task, args.n_reward_samples, args.seed))
             for task in args.tasks]
    offline = np.stack([env.task for env in fixed])
    online = [ZeroShotWrapper(gym.make(ENV_ID, task=task), agent, optimism=args.optimism) for task in args.tasks]
    if isinstance(agent, HierarchicalSC):  # it holds one task: one env at a time, fixed then online, per task
        planner = agent

        def plan(obs: np.ndarray, starts: np.ndarray) -> np.ndarray:
            return planner.predict(obs[0], episode_start=starts)[0][None]

        runs = [run_episodes([env], plan, n_episodes, args.seed, reset, offline[i % len(args.tasks)][None],
                             [args.tasks[i % len(args.tasks)]])[0]
                for i, env in enumerate(fixed + online)]
    else:
        runs = run_episodes(fixed + online, lambda obs, starts: model.predict(obs, deterministic=True)[0],
                            n_episodes, args.seed, reset, np.concatenate([offline, offline]),
                            [*args.tasks, *args.tasks])
    out = {}
    for i, task in enumerate(args.tasks):
        fixed_run, run, env = runs[i], runs[len(args.tasks) + i], online[i]
        out[task] = {
            "offline_returns": fixed_run["returns"],
            "online_returns": run["returns"],
            "offline_reached": fixed_run["reached"],
            "online_reached": run["reached"],
            "first_reward_step": run["first_reward_step"],
            "steps_to_argmax": first_step_from(run["same_argmax"]),
            **{f"steps_to_cosine_{c}": first_step_from(run["cosine"] >= c) for c in COSINES},
            "final_cosine": float(run["cosine"][-1]),
            "final_rel_error": float(run["rel_error"][-1]),
            "clusters_seen": int((env.cluster_counts > 0).sum()),
            "cosine_curve": run["cosine"][args.curve_stride - 1::args.curve_stride].round(4).tolist(),
        }
        print(f"{reset} {task}: final cosine {out[task]['final_cosine']:.3f}, argmax from "
              f"{out[task]['steps_to_argmax']}, online returns {np.round(run['returns'], 1)}, offline "
              f"{np.round(fixed_run['returns'], 1)}", flush=True)
    for wrapper in fixed + online:
        wrapper.close()
    return out


def summarize(per_task: dict[str, dict[str, Any]], n_steps: int) -> dict[str, Any]:
    """Across tasks: how many reached each criterion, and the median steps among those that did."""
    def stat(key: str) -> dict[str, Any]:
        values = [r[key] for r in per_task.values() if r[key] is not None]
        return {"reached": len(values), "median_steps": float(np.median(values)) if values else None}

    online = np.array([r["online_returns"] for r in per_task.values()])
    offline = np.array([r["offline_returns"] for r in per_task.values()])
    return {
        "tasks": len(per_task), "steps": n_steps,
        "first_reward": stat("first_reward_step"), "argmax": stat("steps_to_argmax"),
        **{f"cosine_{c}": stat(f"steps_to_cosine_{c}") for c in COSINES},
        "median_final_cosine": float(np.median([r["final_cosine"] for r in per_task.values()])),
        "online_return_per_episode": online.mean(0).round(2).tolist(),
        "online_success_per_episode": np.mean([r["online_reached"] for r in per_task.values()], 0).round(3).tolist(),
        "offline_success_per_episode": np.mean([r["offline_reached"] for r in per_task.values()], 0).round(3).tolist(),
        "offline_return_per_episode": offline.mean(0).round(2).tolist(),
    }


def report(results: dict[str, Any], command: str) -> str:
    lines = [
        "# Online task inference on the maze goals (ZeroShotWrapper without samples)", "",
        "Agent: " + ("the planning agent (HierarchicalSC, plan mode)." if results.get("agent") == "planning"
                     else "the plain SC policy."), "",
        f"`{command}`", "",
        f"Model: `{results['model']}` (sha256 {results['model_sha256'][:12]}), SCTD3 {results['n_clusters']} "
        f"clusters, dataset `{results['dataset']}` ({results['dataset_transitions']} transitions). Offline w: "
        f"Eq. (10) on {results['n_reward_samples']} relabelled dataset transitions. Online w: the per-cluster "
        f"reward means of every step so far with the count bonus optimism = {results.get('optimism', 0.0)} "
        "(ZeroShotWrapper; 0: the plain means), over episodes of 1000 steps (per start: "
        f"{', '.join(f'{k} {v}' for k, v in results['episodes'].items())}), the agent acting on its current w. "
        "A goal's reward is sparse (tolerance margin 0.03): the plain means stay flat until the agent first comes "
        "near the "
        "goal (first reward: the first step with reward >= 1e-3).", "",
        "| start | tasks with any reward (median first step) | same argmax cluster as offline (median steps, "
        "holding to the end) | cosine >= 0.9 | cosine >= 0.99 | median final cosine | return per episode online |"
        " return per episode, offline w | success per episode online | success per episode, offline w |",
        "|---|---|---|---|---|---:|---|---|---|---|",
    ]
    def cell(stat: dict[str, Any], n_tasks: int) -> str:
        med = "-" if stat["median_steps"] is None else f"{stat['median_steps']:.0f}"
        return f"{stat['reached']}/{n_tasks} ({med})"

    for reset, s in results["summary"].items():
        n = s["tasks"]

        lines.append(f"| {reset} | {cell(s['first_reward'], n)} | {cell(s['argmax'], n)} | "
                     f"{cell(s['cosine_0.9'], n)} | {cell(s['cosine_0.99'], n)} | {s['median_final_cosine']:.3f} | "
                     f"{', '.join(f'{v:.1f}' for v in s['online_return_per_episode'])} | "
                     f"{', '.join(f'{v:.1f}' for v in s['offline_return_per_episode'])} | "
                     f"{', '.join(f'{100 * v:.0f}%' for v in s.get('online_success_per_episode', []))} | "
                     f"{', '.join(f'{100 * v:.0f}%' for v in s.get('offline_success_per_episode', []))} |")
    lines += ["", f"Goals the offline w reaches (mean return > {SOLVED:.0f}) and, among them, those whose online w "
              "reaches them too in its last episode:", ""]
    for reset, per_task in results["per_task"].items():
        solved = [t for t, r in per_task.items() if np.mean(r["offline_returns"]) > SOLVED]
        online = [t for t in solved if per_task[t]["online_returns"][-1] > SOLVED]
        extra = [t for t, r in per_task.items() if t not in solved and r["online_returns"][-1] > SOLVED]
        lines.append(f"- {reset} start: offline {len(solved)} ({', '.join(solved) or '-'}), online too {len(online)} "
                     f"({', '.join(online) or '-'}); online only: {', '.join(extra) or '-'}")
    lines += ["", "Per task (final cosine, steps to the offline argmax; `-`: not within the budget):", "",
              "| task | " + " | ".join(results["summary"]) + " |", "|---|" + "---|" * len(results["summary"])]
    for task in results["tasks"]:
        cells = []
        for reset in results["summary"]:
            r = results["per_task"][reset][task]
            cells.append(f"{r['final_cosine']:.2f}, {r['steps_to_argmax'] or '-'}")
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    lines += ["", f"Wall time {results['wall_s']:.0f} s on a shared 2-core machine (OMP_NUM_THREADS=1).", ""]
    return "\n".join(lines)


def plot(results: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_cos, ax_ret) = plt.subplots(1, 2, figsize=(11, 4))
    stride = results["curve_stride"]
    for (reset, per_task), style in zip(results["per_task"].items(), ("-", "--")):
        for task, r in per_task.items():  # the tasks whose online w ever moved from 0
            curve = np.array(r["cosine_curve"])
            if curve.max() > 0:
                ax_cos.plot(stride * np.arange(1, len(curve) + 1), curve, style, lw=1, label=f"{task}, {reset} start")
        s = results["summary"][reset]
        episodes = np.arange(1, len(s["online_return_per_episode"]) + 1)
        line, = ax_ret.plot(episodes, s["online_return_per_episode"], "o-", label=f"{reset} start, online w")
        ax_ret.plot(episodes, s["offline_return_per_episode"], "s--", color=line.get_color(),
                    label=f"{reset} start, offline w")
    ax_cos.set(xlabel="env steps", ylabel="cosine(online w, offline w)",
               title="goals whose online w left 0 (the others stay at 0)")
    ax_ret.set(xlabel="episode", ylabel="mean return over the goals", title="return per episode")
    ax_cos.legend(fontsize=7)
    ax_ret.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", type=Path, default=Path("runs/zero_shot_maze/sc_seed0/model.zip"))
    parser.add_argument("--dataset", type=Path, default=Path("data/maze_cpu_seed0"))
    parser.add_argument("--train-steps", type=int, default=None, help="if the model is missing (default: preset's)")
    parser.add_argument("--episodes", type=int, nargs="+", default=[5, 3], help="per reset mode")
    parser.add_argument("--resets", nargs="+", default=["urlb", "uniform"])
    parser.add_argument("--tasks", nargs="+", default=[t for t in sc_envs.tasks("point_mass_maze")
                                                       if t.startswith("goal_")])
    parser.add_argument("--n-reward-samples", type=int, default=10_000)
    parser.add_argument("--curve-stride", type=int, default=50)
    parser.add_argument("--optimism", type=float, default=0.5, help="ZeroShotWrapper's count bonus (0: plain means)")
    parser.add_argument("--agent", default="sc", choices=["sc", "planning"],
                        help="the plain SC policy, or the planning agent (HierarchicalSC, plan mode)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/online_inference/online_inference"),
                        help="writes <out>.{json,md,png}")
    parser.add_argument("--from-json", action="store_true", help="only rewrite the md and png from --out's json")
    args = parser.parse_args()
    if args.from_json:
        results = json.loads(args.out.with_suffix(".json").read_text())
        write_text(args.out.with_suffix(".md"), report(results, results["command"]))
        plot(results, args.out.with_suffix(".png"))
        return
    if len(args.episodes) != len(args.resets):
        parser.error(f"--episodes needs one count per reset mode ({len(args.resets)}), got {args.episodes}")
    steps = sc_envs.DOMAINS["point_mass_maze"].episode_steps
    start = time.time()
    model = load_model(args.model, args.dataset, args.train_steps, args.seed)
    data = model.dataset
    assert data is not None
    episodes = dict(zip(args.resets, args.episodes))
    per_task = {reset: measure(model, data, args, reset, episodes[reset]) for reset in args.resets}
    results = {
        "model": str(args.model), "model_sha256": hashlib.sha256(args.model.read_bytes()).hexdigest(),
        "n_clusters": model.n_clusters, "dataset": str(args.dataset), "dataset_transitions": len(data),
        "n_reward_samples": args.n_reward_samples, "episodes": episodes, "seed": args.seed, "optimism": args.optimism,
        "agent": args.agent,
        "tasks": args.tasks, "curve_stride": args.curve_stride,
        "summary": {reset: summarize(per_task[reset], episodes[reset] * steps) for reset in args.resets},
        "per_task": per_task, "wall_s": time.time() - start, "python": platform.python_version(),
        "threads": os.environ.get("OMP_NUM_THREADS"),
    }
    results["command"] = ("OMP_NUM_THREADS=1 nice -n 5 python benchmarks/studies/online_inference.py "
                          + " ".join(sys.argv[1:])).strip()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out.with_suffix(".json"), results)
    write_text(args.out.with_suffix(".md"), report(results, results["command"]))
    plot(results, args.out.with_suffix(".png"))
    print(report(results, results["command"]))


if __name__ == "__main__":
    main()
