"""Zero-shot evaluation: infer each task from relabelled reward samples, then act with no training."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import sc_envs
from tqdm.auto import tqdm


def infer_from_dataset(model: Any, task: str, n_reward_samples: int = 10_000, seed: int = 0) -> np.ndarray:
    """The model's task (or goal) for ``task``, from ``n_reward_samples`` relabelled dataset transitions."""
    data = model.dataset
    if data is None:
        raise ValueError("zero-shot inference needs the model's dataset (pass dataset= to the model or to load)")
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(data), size=min(n_reward_samples, len(data)), replace=False)
    rewards = data.relabel(task)[idx]
    return model.infer_task(data.next_observations[idx], rewards)


def evaluate_zero_shot(
    model: Any,
    env_id: str,
    tasks: list[str] | tuple[str, ...],
    n_episodes: int = 10,
    n_reward_samples: int = 10_000,
    seed: int = 0,
    progress_bar: bool = False,
) -> dict[str, dict[str, Any]]:
    """For each task: relabel reward samples from the model's dataset, infer w, run episodes.

    All (task, episode) pairs run in lockstep, one batched ``predict`` per step. Episodes start
    from the env's standard reset (for the maze: the URLB start in the top-left room).

    :return: per task ``{"return": mean episode return, "returns": [...], "success": mean final-step
        success (goal tasks only, else None)}``
    """
    domain = sc_envs.domain_of(env_id)
    conditions, envs, owners = [], [], []
    for t, task in enumerate(tasks):
        conditions.append(infer_from_dataset(model, task, n_reward_samples, seed))
        for _ in range(n_episodes):
            envs.append(gym.make(env_id, task=task))
            owners.append(t)
    obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)])
    cond = np.stack([conditions[t] for t in owners])
    returns = np.zeros(len(envs))
    done = np.zeros(len(envs), dtype=bool)
    final_physics = [None] * len(envs)
    with tqdm(desc="zero-shot eval", unit="step", disable=not progress_bar) as bar:
        while not done.all():
            active = np.flatnonzero(~done)
            actions, _ = model.predict(np.concatenate([obs[active], cond[active]], -1), deterministic=True)
            for j, i in enumerate(active):
                obs[i], reward, terminated, truncated, info = envs[i].step(actions[j])
                returns[i] += reward
                if terminated or truncated:
                    done[i] = True
                    final_physics[i] = info["physics"]
            bar.update(1)
    for env in envs:
        env.close()
    results: dict[str, dict[str, Any]] = {}
    owners_arr = np.array(owners)
    for t, task in enumerate(tasks):
        mine = np.flatnonzero(owners_arr == t)
        success = sc_envs.success_fn(domain, task)
        results[task] = {
            "return": float(returns[mine].mean()),
            "returns": returns[mine].tolist(),
            "success": None if success is None else float(np.mean(success(np.stack([final_physics[i]
                                                                                    for i in mine])))),
        }
    return results
