"""Zero-shot evaluation: infer each task from relabelled reward samples, then act with no training."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from tqdm.auto import tqdm

import sc_envs
from sb3_sc.common.conditioned import ConditionedTD3
from sb3_sc.common.wrappers import TaskConditionedObservation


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
    conditions: dict[str, np.ndarray] | None = None,
    keep_observations: bool = False,
) -> dict[str, dict[str, Any]]:
    """For each task: relabel reward samples from the model's dataset, infer w, run episodes.

    :param conditions: task -> task vector (or goal, for GoalTD3) to use instead of inferring one
    :param keep_observations: also return each task's task vector (``"condition"``), the
        observations of its episodes (``"observations"``: one (T + 1, obs_dim) array per episode, from
        the reset observation on) and
        whether each episode reached the goal (``"reached"``)

    All (task, episode) pairs run in lockstep, one batched ``predict`` per step. Episodes start
    from the env's standard reset (for the maze: the URLB start in the top-left room).

    :return: per task ``{"return": mean episode return, "returns": [...], "success": fraction of
        episodes that came within the task's tolerance bound of the goal at some step (goal tasks
        only: 0.03 for the maze's evaluation goals, 0.015 for its reach targets; else None)}``
    """
    domain = sc_envs.domain_of(env_id)
    vectors, envs, owners, success_fns = [], [], [], []
    for t, task in enumerate(tasks):
        given = (conditions or {}).get(task)
        vectors.append(given if given is not None else infer_from_dataset(model, task, n_reward_samples, seed))
        success_fns.append(sc_envs.success_fn(domain, task))
        for _ in range(n_episodes):
            envs.append(gym.make(env_id, task=task))
            owners.append(t)
    owner = np.array(owners)
    obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)])
    cond = np.stack([vectors[t] for t in owners])
    visited: list[list[np.ndarray]] = [[o.copy()] for o in obs]
    returns = np.zeros(len(envs))
    reached = np.zeros(len(envs), dtype=bool)
    done = np.zeros(len(envs), dtype=bool)
    with tqdm(desc="zero-shot eval", unit="step", disable=not progress_bar) as bar:
        while not done.all():
            active = np.flatnonzero(~done)
            actions, _ = model.predict(np.concatenate([obs[active], cond[active]], -1), deterministic=True)
            for j, i in enumerate(active):
                obs[i], reward, terminated, truncated, info = envs[i].step(actions[j])
                if keep_observations:
                    visited[i].append(obs[i].copy())
                returns[i] += reward
                success = success_fns[owner[i]]
                if success is not None:
                    reached[i] |= bool(success(info["physics"][None])[0])
                done[i] = terminated or truncated
            bar.update(1)
    for env in envs:
        env.close()
    results: dict[str, dict[str, Any]] = {}
    for t, task in enumerate(tasks):
        results[task] = {"return": float(returns[owner == t].mean()), "returns": returns[owner == t].tolist(),
                         "success": None if success_fns[t] is None else float(reached[owner == t].mean())}
        if keep_observations:
            results[task]["condition"] = vectors[t]
            results[task]["reached"] = reached[owner == t].tolist()
            results[task]["observations"] = [np.stack(visited[i]) for i in np.flatnonzero(owner == t)]
    return results


class ZeroShotEvalCallback(EvalCallback):
    """SB3 ``EvalCallback`` on one task, zero-shot: before each evaluation the task vector is
    re-inferred from the model's dataset and fixed on a :class:`TaskConditionedObservation` env.

    Logs ``eval/mean_reward`` (and saves the best model with ``best_model_save_path``) as SB3 does.
    """

    model: ConditionedTD3

    def __init__(self, env_id: str, task: str, n_reward_samples: int = 10_000, seed: int = 0,
                 **kwargs: Any) -> None:
        self.env_id, self.task_name, self.n_reward_samples, self.seed = env_id, task, n_reward_samples, seed
        super().__init__(gym.make(env_id, task=task), **kwargs)

    def _init_callback(self) -> None:
        make = lambda: Monitor(TaskConditionedObservation(gym.make(self.env_id, task=self.task_name),  # noqa: E731
                                                          self.model._condition_dim()))
        self.eval_env = DummyVecEnv([make])
        super()._init_callback()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            w = infer_from_dataset(self.model, self.task_name, self.n_reward_samples, self.seed)
            self.eval_env.env_method("set_task", w)
        return super()._on_step()
