"""Zero-shot on envs sb3_sc was not written for, as a new user would run it: the default data, ``--preset auto``.

Rows: gymnasium-robotics ``PointMaze_Medium-v3`` and ``PointMaze_Large-v3`` (their own random goals
and starts, their own sparse reward and ``info["success"]``), ``MountainCarContinuous-v0`` and
MuJoCo ``Reacher-v5`` (their own reward, as the dataset recorded it), and ``HalfCheetah-v5`` run
forward and run backward (reward: the torso's x velocity, observation 8, with the sign; one model
for both). Per env and seed: 200,000 transitions of uniform random actions from the env's own
resets (``auto_preset``'s data, what ``sb3-sc train`` collects; ``mountaincar_ou``: temporally correlated
actions, ``--policy ou``, whose data reach the flag where uniform ones never do), SCTD3 at ``--preset auto``, then
zero-shot episodes (``evaluate_on_env``) of the plain SC policy and the planning agent
(``HierarchicalSC``, auto mode), beside a random policy and, on the rows with one reward, the
oracle: SB3's TD3 trained offline on the same data with the true reward for the same gradient steps.
On the rows scored by the env's own reward (MountainCar, Reacher), also ``CostAwareSC`` (``cost_aware``):
the same model paying the control cost it fits beside the clusters on the same reward samples.
On the PointMaze rows, also online inference (no samples: only the rewards the env returns, with the
optimistic start): per goal, 5 episodes from the same reset (seed), statistics carried over.
Online, both the plain SC policy and the planning agent. ``online`` measures that part again on the saved
models of the goal rows done, after a change of the online rule, and records the commit that measured it
(``online_commit``).

Score per row: the mean return; the success rate where the env reports one; the features' fit of the task
(``SCTD3.reward_fit``: R^2 of phi(s') . w on the reward samples; rows with a fixed task); and
(zero-shot - random) / (oracle - random), the share of the oracle's gain, with 95% stratified
bootstrap intervals over seeds (as the zero-shot grid). One json per (env, seed) in
``results/foreign_envs/`` as each finishes (a rerun skips those done), then the table and plot.

Run: ``OMP_NUM_THREADS=1 nohup nice -n 10 python benchmarks/studies/foreign_envs.py run --seeds 0 1 2 &``
(about an hour per env and seed on one core); ``report`` rewrites the table and plot from the jsons.
``--tiny``: a minute-long smoke run of the whole path (tiny data and networks, not the results).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3 import TD3

from sb3_sc import SCTD3, CostAwareSC, HierarchicalSC, OfflineDataset, make_env, pipeline
from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import describe_machine
from sb3_sc.evaluation import evaluate_on_env
from sb3_sc.experiments.algorithms import fit_oracle, offline_td3, oracle_kwargs
from sb3_sc.experiments.provenance import git_revision
from sb3_sc.experiments.scores import aggregate_mean, stratified_bootstrap
from sb3_sc.zoo import auto_preset

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results" / "foreign_envs"
RUNS = ROOT / "runs" / "foreign_envs"
TINY: dict[str, Any] = {"steps": 3_000, "gradient_steps": 50, "episodes": 2, "online_goals": 2,
        "policy_kwargs": {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}}


def x_velocity(sign: float) -> Callable[[np.ndarray], np.ndarray]:
    """HalfCheetah's run reward of next observations: the torso's x velocity (observation 8), times ``sign``."""
    return lambda next_obs: sign * next_obs[:, 8]


@dataclass(frozen=True)
class Row:
    """One row: an env, its task (None: the env's own reward or goals) and how to score it."""

    env_id: str
    reward: Callable[[np.ndarray], np.ndarray] | None = None
    goals: bool = False  # a goal env: no single-reward oracle; online inference measured per goal
    episodes: int = 10
    data_policy: str | None = None  # how the data is collected; None: the auto preset's (uniform random)


ROWS = {
    "pointmaze_medium": Row("PointMaze_Medium-v3", goals=True, episodes=20),
    "pointmaze_large": Row("PointMaze_Large-v3", goals=True, episodes=20),
    "mountaincar": Row("MountainCarContinuous-v0"),
    "mountaincar_ou": Row("MountainCarContinuous-v0", data_policy="ou"),  # data that reach the flag
    "reacher": Row("Reacher-v5", episodes=20),
    "halfcheetah_forward": Row("HalfCheetah-v5", reward=x_velocity(1.0)),
    "halfcheetah_backward": Row("HalfCheetah-v5", reward=x_velocity(-1.0)),
}


def run_folder(row: Row, seed: int, tiny: bool) -> Path:
    """Where the row's data and model live (shared by the rows of one env and data policy)."""
    name = f"{row.env_id}-seed{seed}" if row.data_policy is None else f"{row.env_id}-{row.data_policy}-seed{seed}"
    return RUNS / ("tiny" if tiny else "full") / name


def suite_dataset(row: Row, seed: int, tiny: bool) -> OfflineDataset:
    """The row's reward-free data for ``seed``, as ``--preset auto`` collects them (loaded where collected)."""
    preset = auto_preset(make_env(row.env_id))
    if tiny:
        preset["dataset"]["steps"] = TINY["steps"]
    if row.data_policy is not None:
        preset["dataset"]["policy"] = row.data_policy
    return pipeline.dataset_for(row.env_id, preset, run_folder(row, seed, tiny) / "dataset", seed)


def trained(row: Row, seed: int, tiny: bool) -> tuple[Any, Path]:
    """The row's SCTD3 at ``--preset auto`` for ``seed`` (data and model in :func:`run_folder`)."""
    env_id, run = row.env_id, run_folder(row, seed, tiny)
    data = suite_dataset(row, seed, tiny)
    if (run / "model.zip").is_file():
        return SCTD3.load(run / "model.zip", dataset=data, device="cpu"), run
    overrides = {"policy_kwargs": TINY["policy_kwargs"]} if tiny else {}
    steps = TINY["gradient_steps"] if tiny else None
    return pipeline.train(env_id, data, run, preset="auto", steps=steps, seed=seed, device="cpu", **overrides), run


def oracle(row: Row, model: Any, run: Path, name: str, seed: int, tiny: bool) -> Any:
    """SB3 TD3 trained offline on the model's data with the row's true reward, the same gradient steps."""
    data = model.dataset
    rewards = data.relabel(row.reward) if row.reward is not None else data.rewards
    return offline_oracle(row.env_id, data, rewards, run / f"oracle_{name}", seed, tiny)


def offline_oracle(env_id: str, data: OfflineDataset, rewards: np.ndarray, out: Path, seed: int, tiny: bool) -> Any:
    """SB3 TD3 trained offline on ``data`` with ``rewards`` at ``--preset auto``'s gradient steps, saved in ``out``
    (loaded from there where saved)."""
    if (out / "model.zip").is_file():
        return TD3.load(out / "model.zip", device="cpu")
    config = oracle_kwargs(pipeline.preset_args(env_id, "auto", make_env(env_id), len(data)))
    steps = TINY["gradient_steps"] if tiny else config["n_timesteps"]
    td3 = offline_td3(make_env(env_id), data, rewards, config, seed, out, device="cpu")
    fit_oracle(td3, steps)
    td3.save(out / "model.zip")
    return td3


def online_per_goal(agent: Any, env_id: str, n_goals: int, seed: int, n_episodes: int = 5) -> dict[str, Any]:
    """Online inference from the env's rewards only: per goal (one reset seed: the same goal and start),
    ``n_episodes`` episodes with the statistics carried over; the episode of the first reward and of the
    first success (None: never)."""
    runs = [evaluate_on_env(agent, lambda: make_env(env_id), online=True, n_episodes=n_episodes,
                            reset_seeds=[10_000 + 1_000 * seed + goal] * n_episodes) for goal in range(n_goals)]
    first_success = [r["first_success_episode"] for r in runs]
    return {"first_reward_episode": [r["first_reward_episode"] for r in runs], "first_success_episode": first_success,
            "success_within_5": float(np.mean([e is not None for e in first_success]))}


def online_results(planning: HierarchicalSC, row: Row, seed: int, tiny: bool,
                   revision: dict[str, Any]) -> dict[str, Any]:
    """Online inference on a goal row, for the plain SC policy (``online``) and the planning agent
    (``online_planning``, which holds the SC model), with the commit that measured them (``revision``: the
    tree at the start)."""
    n_goals = TINY["online_goals"] if tiny else 20
    return {"online": online_per_goal(planning.model, row.env_id, n_goals, seed),
            "online_planning": online_per_goal(planning, row.env_id, n_goals, seed),
            "online_commit": revision}


def evaluation_seed(seed: int) -> int:
    """The seed of a job's evaluation (its episodes and its reward samples), apart from training's."""
    return 1_000 * (seed + 1)


def run_job(name: str, row: Row, seed: int, tiny: bool) -> dict[str, Any]:
    start, commit = time.time(), git_revision()  # the code that runs: the tree at the start
    model, run = trained(row, seed, tiny)
    n_episodes = TINY["episodes"] if tiny else row.episodes

    def evaluate(agent: Any) -> dict[str, Any]:
        return evaluate_on_env(agent, lambda: make_env(row.env_id), reward_of=row.reward, n_episodes=n_episodes,
                               seed=evaluation_seed(seed))

    planning = HierarchicalSC(model, seed=seed)
    agents = {"sc": model, "planning": planning, "random": None}
    if row.reward is None and not row.goals:  # the env's own reward, which may charge the actions
        agents["cost_aware"] = CostAwareSC.from_dataset(model, seed=evaluation_seed(seed))
    if not row.goals:
        agents["oracle"] = oracle(row, model, run, name, seed, tiny)
    result = {"row": name, "env_id": row.env_id, "seed": seed, "tiny": tiny, "commit": commit,
              "machine": describe_machine(), "transitions": len(model.dataset),
              "gradient_steps": int(model.num_timesteps),
              "agents": {agent_name: evaluate(agent) for agent_name, agent in agents.items()}}
    if row.goals:
        result.update(online_results(planning, row, seed, tiny, commit))
    result["wall_s"] = round(time.time() - start, 1)
    return result


def results_folder(tiny: bool) -> Path:
    """results/foreign_envs, or for a smoke run a folder under runs/ (outside git)."""
    return RUNS / "tiny" / "results" if tiny else RESULTS


def result_path(name: str, seed: int, tiny: bool) -> Path:
    return results_folder(tiny) / f"{name}-seed{seed}.json"


def gain_share(agents: dict[str, Any], zero_shot: str) -> float | None:
    """(zero-shot - random) / (oracle - random); None without an oracle or with one no better than random (the
    report lists those)."""
    if "oracle" not in agents or zero_shot not in agents:
        return None
    gap = agents["oracle"]["return"] - agents["random"]["return"]
    return (agents[zero_shot]["return"] - agents["random"]["return"]) / gap if gap > 0 else None


def oracle_below_random(done: dict[str, Any]) -> list[str]:
    """A line per job whose oracle did no better than random actions: its gain is undefined."""
    lines = []
    for key, result in done.items():
        agents = result["agents"]
        if "oracle" in agents and agents["oracle"]["return"] <= agents["random"]["return"]:
            lines.append(f"- {key}: oracle {agents['oracle']['return']:.1f}, random {agents['random']['return']:.1f}")
    return ["", "Gain undefined, the oracle no better than random actions:", *lines] if lines else []


def report(tiny: bool) -> str:
    folder = results_folder(tiny)
    done = {p.stem: json.loads(p.read_text()) for p in sorted(folder.glob("*-seed*.json"))}
    lines = [f"# {__doc__.splitlines()[0]}", "", "`OMP_NUM_THREADS=1 python benchmarks/studies/foreign_envs.py run "
             "--seeds 0 1 2`", "",
             "Mean over seeds, 95% bootstrap interval over seeds in brackets (one seed: no interval). Success: the "
             "env's own, share of episodes. Gain: (zero-shot - random) / (oracle - random).", "",
             "| row | seeds | SC return | planning return | cost-aware return | random return | oracle return | "
             "SC success | planning success | SC gain | planning gain | cost-aware gain | online, goals solved "
             "within 5 episodes: SC | online: planning | reward fit (R^2) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name in ROWS:
        runs = [r for key, r in done.items() if key.startswith(f"{name}-seed")]
        if not runs:
            continue

        def cell(values: list[float | None], percent: bool = False) -> str:
            xs = np.array([v for v in values if v is not None], dtype=float)
            if len(xs) == 0:
                return "-"
            scale = 100 if percent else 1
            text = f"{scale * xs.mean():.0f}{'%' if percent else ''}" if percent else f"{xs.mean():.1f}"
            if len(xs) > 1:
                est = stratified_bootstrap(aggregate_mean, xs[:, None])
                text += f" [{scale * est.low:.{0 if percent else 1}f}, {scale * est.high:.{0 if percent else 1}f}]"
            return text

        def get(agent: str, key: str, runs: list[dict[str, Any]] = runs) -> list[Any]:
            return [r["agents"][agent].get(key) if agent in r["agents"] else None for r in runs]

        online = {key: [r[key]["success_within_5"] for r in runs if key in r] for key in ("online", "online_planning")}
        lines.append(f"| {name} | {len(runs)} | {cell(get('sc', 'return'))} | {cell(get('planning', 'return'))} | "
                     f"{cell(get('cost_aware', 'return'))} | {cell(get('random', 'return'))} | "
                     f"{cell(get('oracle', 'return'))} | "
                     f"{cell(get('sc', 'success'), True)} | {cell(get('planning', 'success'), True)} | "
                     f"{cell([gain_share(r['agents'], 'sc') for r in runs])} | "
                     f"{cell([gain_share(r['agents'], 'planning') for r in runs])} | "
                     f"{cell([gain_share(r['agents'], 'cost_aware') for r in runs])} | "
                     f"{cell(online['online'], True)} | {cell(online['online_planning'], True)} | "
                     f"{fit_cell(get('sc', 'reward_fit'))} |")
    lines += oracle_below_random(done)
    lines += reward_parts_table(done)
    text = "\n".join(lines) + "\n"
    write_text(folder / "README.md", text)
    _plot(done, folder / "foreign_envs.png")
    return text


def fit_cell(values: list[float | None]) -> str:
    """The features' fit of a row's task (``SCTD3.reward_fit``), mean over the seeds that measured it."""
    measured = [v for v in values if v is not None]
    return f"{np.mean(measured):.2f}" if measured else "-"


def reward_parts_table(done: dict[str, Any]) -> list[str]:
    """Rows scored by the env's own reward whose env reports its parts (``info["reward_*"]``): each agent's
    mean episode sum of each part, over the seeds that report it (what a zero-shot agent gains or loses, part
    by part)."""
    lines = []
    for name, row in ROWS.items():
        runs = [r for key, r in done.items() if key.startswith(f"{name}-seed")]
        if row.reward is not None or not runs:
            continue
        agents = dict.fromkeys(a for r in runs for a in r["agents"])
        parts: dict[str, dict[str, float]] = {}
        for agent in agents:
            reported = [r["agents"][agent].get("reward_parts", {}) for r in runs if agent in r["agents"]]
            names = {p for by_part in reported for p in by_part}
            parts[agent] = {p: float(np.mean([by_part[p] for by_part in reported if p in by_part])) for p in names}
        table = pipeline.reward_parts_markdown(parts)
        if table:
            seeds = sum(any(a.get("reward_parts") for a in r["agents"].values()) for r in runs)
            lines += ["", f"{name} ({seeds} seed{'s' * (seeds > 1)}):", *table[1:]]
    return lines


def _plot(done: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in ROWS if any(k.startswith(f"{n}-seed") for k in done)]
    if not names:
        return
    fig, ax = plt.subplots(figsize=(max(4.5, 1.6 * len(names) + 2), 3.5))
    agents = ("sc", "planning", "oracle")
    for j, agent in enumerate(agents):
        shares = []
        for name in names:
            runs = [r for k, r in done.items() if k.startswith(f"{name}-seed")]
            if ROWS[name].goals:
                values = [r["agents"][agent]["success"] for r in runs if agent in r["agents"]]
            else:
                gains = [gain_share(r["agents"], "sc" if agent == "oracle" else agent) for r in runs]
                # the oracle's share is 1 by definition; none where the oracle did no better than random
                values = [1.0 if agent == "oracle" else g for g in gains if g is not None]
            shares.append(float(np.mean(values)) if values else np.nan)
        ax.bar(np.arange(len(names)) + 0.27 * (j - 1), shares, 0.27, label=agent)
    ax.set_xticks(np.arange(len(names)), names, rotation=20, ha="right")
    ax.set_ylabel("success (mazes)\nshare of the oracle's gain (others)", fontsize=8)
    ax.axhline(0, color="k", lw=0.5)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run the jobs not yet done, then write the report")
    run.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS))
    run.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    run.add_argument("--tiny", action="store_true", help="tiny data and networks: a smoke run of the path")
    run.add_argument("--again", action="store_true",
                     help="rerun jobs whose result exists (their saved data, model and oracle are reused)")
    again = sub.add_parser("online", help="measure online inference again on the goal rows done (saved models)")
    again.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    again.add_argument("--tiny", action="store_true")
    fit = sub.add_parser("fit", help="the features' fit of each fixed-task row's task, on its saved model")
    fit.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    fit.add_argument("--tiny", action="store_true")
    rep = sub.add_parser("report", help="rewrite the table and plot from the jsons")
    rep.add_argument("--tiny", action="store_true")
    args = parser.parse_args()
    if args.command == "run":
        for seed in args.seeds:
            for name in args.rows:
                path = result_path(name, seed, args.tiny)
                if path.is_file() and not args.again:
                    continue
                result = run_job(name, ROWS[name], seed, args.tiny)
                write_json(path, result)
                print(f"{name} seed {seed}: " + ", ".join(
                    f"{agent} {r['return']:.1f}" + ("" if r["success"] is None else f" ({100 * r['success']:.0f}%)")
                    for agent, r in result["agents"].items()), flush=True)
                report(args.tiny)
    if args.command == "online":
        revision = git_revision()  # the code that runs: the tree at the start
        for seed in args.seeds:
            for name in (n for n, row in ROWS.items() if row.goals):
                path = result_path(name, seed, args.tiny)
                if path.is_file():
                    result = json.loads(path.read_text())
                    model, _ = trained(ROWS[name], seed, args.tiny)
                    planning = HierarchicalSC(model, seed=seed)
                    result.update(online_results(planning, ROWS[name], seed, args.tiny, revision))
                    write_json(path, result)
                    print(f"{name} seed {seed}: online, goals solved within 5 episodes: SC "
                          f"{100 * result['online']['success_within_5']:.0f}%, planning "
                          f"{100 * result['online_planning']['success_within_5']:.0f}%", flush=True)
    if args.command == "fit":  # evaluate_on_env measures it for rows run since; this fills in the others
        for seed in args.seeds:
            for name in (n for n, row in ROWS.items() if not row.goals):
                path = result_path(name, seed, args.tiny)
                if path.is_file():
                    result = json.loads(path.read_text())
                    model, _ = trained(ROWS[name], seed, args.tiny)
                    samples = reward_samples(model.dataset, ROWS[name].reward, seed=evaluation_seed(seed))
                    for agent in ("sc", "planning"):
                        result["agents"][agent]["reward_fit"] = model.reward_fit(*samples)
                    write_json(path, result)
                    print(f"{name} seed {seed}: reward fit {result['agents']['sc']['reward_fit']:.2f}", flush=True)
    print(report(args.tiny))


if __name__ == "__main__":
    main()
