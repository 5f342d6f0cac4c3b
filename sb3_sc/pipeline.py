"""The main job, as functions: collect or load data, train from a preset, evaluate zero-shot, report."""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import yaml
from stable_baselines3.common.logger import configure

import sc_envs
from sb3_sc.common.datasets import OfflineDataset, RewardFn
from sb3_sc.common.envs import make_env
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.machine import describe_machine, machine_line
from sb3_sc.common.protocols import Predictor, ZeroShotModel
from sb3_sc.evaluation import evaluate_on_env, evaluate_zero_shot
from sb3_sc.sctd3 import SCTD3, CostAwareSC
from sb3_sc.zoo import AUTO_PRESET, DEFAULT_PRESET, RUN_KEYS, auto_preset, has_preset, load_preset, with_overrides

if TYPE_CHECKING:
    from sb3_sc.planning import HierarchicalSC


def preset_args(env_id: str, preset: str | None = None, env: gym.Env | None = None,
                n_transitions: int | None = None) -> dict[str, Any]:
    """The SCTD3 arguments (and run keys) of ``preset`` for ``env_id``: a file preset, or ``"auto"``
    (:func:`~sb3_sc.zoo.auto_preset`, sized for ``env`` and a dataset of ``n_transitions``).

    :param preset: None: ``cpu`` where the env has an entry in it, else ``auto``
    """
    if preset is None:
        preset = DEFAULT_PRESET if has_preset(env_id) else AUTO_PRESET
    if preset != AUTO_PRESET:
        return load_preset(env_id, preset)
    if env is not None:
        return auto_preset(env, n_transitions)
    made = make_env(env_id)
    try:
        return auto_preset(made, n_transitions)
    finally:
        made.close()


def existing_dataset(path: str | os.PathLike) -> OfflineDataset | None:
    """The dataset at ``path``; None if nothing is there. An existing path that holds no dataset is an error
    (:class:`~sb3_sc.common.datasets.DatasetError`), never collected over."""
    return OfflineDataset.load(path) if Path(path).exists() else None


def dataset_for(env_id: str, preset: dict[str, Any], path: str | os.PathLike, seed: int,
                env_kwargs: dict[str, Any] | None = None, obs_keys: list[str] | None = None) -> OfflineDataset:
    """The dataset at ``path`` (:func:`existing_dataset`), collected there first as the preset says if nothing is
    there."""
    data = existing_dataset(path)
    if data is not None:
        return data
    env = make_env(env_id, env_kwargs, obs_keys)
    spec = preset["dataset"]
    data = OfflineDataset.collect(env, spec["steps"], policy=spec["policy"], seed=seed)
    env.close()
    data.save(path, overwrite=True)
    return data


def train(env_id: str, dataset: OfflineDataset, out: str | os.PathLike, preset: str | None = DEFAULT_PRESET,
          steps: int | None = None, seed: int = 0, device: str = "auto", env_kwargs: dict[str, Any] | None = None,
          obs_keys: list[str] | None = None, **overrides: Any) -> SCTD3:
    """Train SCTD3 offline with a preset (``"auto"``: sized for the env and ``dataset``); writes ``model.zip``,
    ``preset.yml`` (the arguments it used), ``progress.csv`` and ``training_curves.png``."""
    out = Path(out)
    env = make_env(env_id, env_kwargs, obs_keys)
    args = with_overrides(preset_args(env_id, preset, env, len(dataset)), overrides)
    n_steps = steps if steps is not None else args["n_timesteps"]
    if n_steps < 1:
        raise ValueError(f"steps must be >= 1 gradient steps, got {n_steps}")
    used = {**args, "n_timesteps": n_steps, "dataset": str(dataset.path) if dataset.path else args["dataset"],
            "dataset_transitions": len(dataset), **({"env_kwargs": env_kwargs} if env_kwargs else {}),
            **({"obs_keys": list(obs_keys)} if obs_keys else {})}
    for key in RUN_KEYS:
        args.pop(key, None)
    model = SCTD3("MlpPolicy", env, dataset=dataset, seed=seed, device=device, verbose=0, **args)
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))
    model.learn(n_steps, progress_bar=True)
    model.save(out / "model.zip")
    write_text(out / "preset.yml", yaml.safe_dump({env_id: used}, sort_keys=False))  # beside the model it made
    _plot_curves(out)
    return model


def _plot_curves(out: Path) -> None:
    if importlib.util.find_spec("matplotlib") is None:  # in the `viz` extra; sb3_sc.viz imports it when drawing
        return
    from sb3_sc.viz import plot_training_curves

    plot_training_curves(out / "progress.csv", out / "training_curves.png")


def evaluate(model: ZeroShotModel, env_id: str, out: str | os.PathLike, tasks: list[str] | None = None,
             n_episodes: int = 10, seed: int = 0,
             agents: Mapping[str, ZeroShotModel | HierarchicalSC] | None = None) -> dict[str, Any]:
    """Zero-shot returns and successes on ``tasks`` (all of the env's by default); writes ``report.md``/``.json``.

    :param agents: more agents to evaluate beside ``model`` (name -> agent, e.g. a
        :class:`~sb3_sc.planning.HierarchicalSC`), reported side by side
    :return: the results of ``model``
    """
    out = Path(out)
    tasks = list(tasks or sc_envs.tasks(sc_envs.domain_of(env_id)))
    columns = {"SC policy": model, **(agents or {})}
    results = {name: evaluate_zero_shot(agent, env_id, tasks, n_episodes=n_episodes, seed=seed, progress_bar=True)
               for name, agent in columns.items()}
    machine = describe_machine()
    write_json(out / "report.json", {"env_id": env_id, "n_episodes": n_episodes, "seed": seed, "machine": machine,
                                     "tasks": results["SC policy"],
                                     "agents": {name: r for name, r in results.items() if name != "SC policy"}})
    write_text(out / "report.md", report_markdown(env_id, results, n_episodes, seed,
                                                  curves=(out / "training_curves.png").exists(), machine=machine))
    return results["SC policy"]


def evaluate_env(model: ZeroShotModel, env_id: str, out: str | os.PathLike, reward_of: RewardFn | None = None,
                 reward_name: str | None = None, n_episodes: int = 10, seed: int = 0,
                 agents: Mapping[str, ZeroShotModel | HierarchicalSC | Predictor] | None = None,
                 env_kwargs: dict[str, Any] | None = None,
                 obs_keys: list[str] | None = None) -> dict[str, dict[str, Any]]:
    """Zero-shot return and success on any Gymnasium env, beside a random policy; writes ``report.md``/``.json``.

    The task is ``reward_of`` (a reward function of next observations) where given, else the env's own:
    a goal env's goal at every reset, or the reward the dataset recorded (:func:`evaluate_on_env`). On that
    recorded reward an SCTD3 is also evaluated as :class:`~sb3_sc.CostAwareSC` (``"cost-aware SC"``), which pays
    the control cost the reward may charge.

    :param reward_name: how the report names ``reward_of`` (e.g. its ``MODULE:FUNCTION``)
    :param agents: more agents beside ``model`` (name -> agent, e.g. a :class:`~sb3_sc.planning.HierarchicalSC`)
    :return: agent name -> :func:`evaluate_on_env`'s result, the random policy's under ``"random"``
    """
    out = Path(out)
    make = lambda: make_env(env_id, env_kwargs, obs_keys)  # noqa: E731
    columns: dict[str, Any] = {"SC policy": model, **(agents or {}), "random": None}
    results = {name: evaluate_on_env(agent, make, reward_of=reward_of, n_episodes=n_episodes, seed=seed,
                                     progress_bar=True) for name, agent in columns.items()}
    scored = results["random"]["task"]
    if scored == "own reward" and isinstance(model, SCTD3) and model.dataset is not None:  # may charge actions
        results["cost-aware SC"] = evaluate_on_env(CostAwareSC.from_dataset(model, seed=seed), make,
                                                   n_episodes=n_episodes, seed=seed, progress_bar=True)
    task = reward_name or {"reward_of": "reward_of", "goals": "the env's goals (compute_reward)",
                           "own reward": "the env's own reward"}[scored]
    machine = describe_machine()
    write_json(out / "report.json", {"env_id": env_id, "env_kwargs": env_kwargs or {}, "task": task,
                                     "n_episodes": n_episodes, "seed": seed, "machine": machine, "agents": results})
    lines = [f"# Zero-shot evaluation on {env_id}", "",
             f"Task: {task}; {n_episodes} episodes from the env's own resets (seeds {seed} to "
             f"{seed + n_episodes - 1}). Success: the env's `info[\"success\"]`/`info[\"is_success\"]` at "
             "some step.", "",
             "| agent | mean return | success | first rewarded episode | first success |", "|---|---:|---:|---:|---:|"]
    for name, r in results.items():
        cells = [f"{r['return']:.1f}", "" if r["success"] is None else f"{100 * r['success']:.0f}%",
                 str(r["first_reward_episode"] or "never"), str(r["first_success_episode"] or "never")]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    fit = results["SC policy"]["reward_fit"]
    if fit is not None:
        lines += ["", f"The features' fit of the task (R^2 of phi(s') . w on the reward samples): {fit:.2f}. Low on a "
                  "dense reward, the clusters cannot tell the states it rewards from the others; a sparse one may "
                  "still be pursued (`SCTD3.reward_fit`)."]
    if scored == "own reward":  # which part of the env's reward each agent gains or loses
        lines += reward_parts_markdown({name: r["reward_parts"] for name, r in results.items()})
    lines += ["", machine_note(machine)]
    write_text(out / "report.md", "\n".join(lines) + "\n")
    return results


def machine_note(machine: dict[str, Any]) -> str:
    """A report's last line: what measured it, and that one seed is one draw."""
    return (f"Measured on {machine_line(machine)}. One seed is one draw: other seeds, and other CPUs for the same "
            "seed (torch picks its kernels by CPU), give other numbers.")


def reward_parts_markdown(parts: Mapping[str, Mapping[str, float]]) -> list[str]:
    """Lines of a markdown table, agent by agent, of the env's reward parts (name -> part -> mean episode sum,
    :func:`~sb3_sc.evaluation.evaluate_on_env`'s ``"reward_parts"``; ``-``: not reported); none without parts."""
    names = sorted({part for by_part in parts.values() for part in by_part})
    if not names:
        return []
    lines = ["", "The env's own reward, part by part (mean episode sum of `info[\"reward_*\"]`):", "",
             "| agent | " + " | ".join(f"`{part}`" for part in names) + " |", "|---|" + "---:|" * len(names)]
    return lines + [f"| {agent} | " + " | ".join(f"{by_part[part]:.1f}" if part in by_part else "-" for part in names)
                    + " |" for agent, by_part in parts.items()]


def report_markdown(env_id: str, results: dict[str, dict[str, dict[str, Any]]], n_episodes: int, seed: int,
                    curves: bool = False, machine: dict[str, Any] | None = None) -> str:
    """Per-task return and success of each agent (name -> task -> result) as a markdown table (with the
    training curves when there are some, and the machine that measured them: :func:`describe_machine`)."""
    names = list(results)
    lines = [f"# Zero-shot evaluation on {env_id}", "",
             f"{n_episodes} episodes per task from the standard start, seed {seed}; the task vector is "
             "inferred from 10,000 relabelled dataset transitions.", "",
             "| task | " + " | ".join(f"{n}: mean return | {n}: success" for n in names) + " |",
             "|---|" + "---:|---:|" * len(names)]
    for task in results[names[0]]:
        cells = []
        for name in names:
            r = results[name][task]
            cells += [f"{r['return']:.1f}", "" if r["success"] is None else f"{100 * r['success']:.0f}%"]
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    for name in names:
        goals = [r["success"] for t, r in results[name].items() if t.startswith("goal_") and r["success"] is not None]
        if goals:
            lines += ["", f"{name}: success over the {len(goals)} evaluation goal{'s' * (len(goals) > 1)}: "
                      f"**{100 * sum(goals) / len(goals):.0f}%**."]
    if machine is not None:
        lines += ["", machine_note(machine)]
    if curves:
        lines += ["", "![training curves](training_curves.png)"]
    return "\n".join(lines) + "\n"
