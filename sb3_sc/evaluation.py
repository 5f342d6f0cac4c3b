"""Zero-shot evaluation: infer each task from relabelled reward samples, then act with no training."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from tqdm.auto import tqdm

import sc_envs
from sb3_sc.common.conditioned import ConditionedTD3
from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.envs import has_goals
from sb3_sc.common.observations import dict_observation
from sb3_sc.common.protocols import Predictor, ZeroShotModel
from sb3_sc.planning import HierarchicalSC
from sb3_sc.sctd3 import SCTD3
from sb3_sc.wrappers import APPROX_REWARD_KEY, TaskConditionedObservation, ZeroShotWrapper


def infer_from_dataset(model: ZeroShotModel, task: str | None, n_reward_samples: int = 10_000,
                       seed: int = 0) -> np.ndarray:
    """The model's task (or goal) for ``task``, from ``n_reward_samples`` relabelled dataset transitions (None:
    the rewards the env returned while the dataset was collected)."""
    return model.infer_task(*reward_samples(model.dataset, task, n_reward_samples, seed))


@dataclass
class Episodes:
    """What :func:`rollout` saw: per episode its return, whether it reached its goal, and (kept on
    request) its observations from the reset observation on, shape (T + 1, obs_dim)."""

    returns: np.ndarray
    reached: np.ndarray
    observations: list[np.ndarray]


Act = Callable[[np.ndarray, np.ndarray], np.ndarray]


def rollout(envs: list[gym.Env], act: Act, seed: int | Sequence[int] = 0,
            success_fns: list[Callable[[np.ndarray], np.ndarray] | None] | None = None,
            keep_observations: bool = False, progress_bar: bool = False) -> Episodes:
    """One episode in each env, all in lockstep: ``act(observations, episode_start)`` gives every env's
    action at once (rows of finished envs are ignored).

    :param seed: env ``i`` resets with ``seed + i``, or with ``seed[i]`` given one seed per env
    :param success_fns: per env, physics states -> whether each is at the goal (None: no goal)
    """
    success_fns = success_fns or [None] * len(envs)
    if np.ndim(seed) == 0:  # an int, or a NumPy integer
        seeds = [int(cast(int, seed)) + i for i in range(len(envs))]
    else:
        seeds = [int(s) for s in cast(Sequence[int], seed)]
    if len(seeds) != len(envs):
        raise ValueError(f"{len(seeds)} reset seeds for {len(envs)} envs")
    obs = np.stack([env.reset(seed=s)[0] for s, env in zip(seeds, envs)])
    visited: list[list[np.ndarray]] = [[o.copy()] for o in obs]
    returns = np.zeros(len(envs))
    reached = np.zeros(len(envs), dtype=bool)
    done = np.zeros(len(envs), dtype=bool)
    start = np.ones(len(envs), dtype=bool)
    with tqdm(desc="zero-shot eval", unit="step", disable=not progress_bar) as bar:
        while not done.all():
            actions = act(obs, start)
            start[:] = False
            for i in np.flatnonzero(~done):
                obs[i], reward, terminated, truncated, info = envs[i].step(actions[i])
                if keep_observations:
                    visited[i].append(obs[i].copy())
                returns[i] += reward
                success = success_fns[i]
                if success is not None:
                    reached[i] |= bool(success(info["physics"][None])[0])
                done[i] = terminated or truncated
            bar.update(1)
    for env in envs:
        env.close()
    return Episodes(returns, reached, [np.stack(v) for v in visited] if keep_observations else [])


def evaluate_zero_shot(
    model: ZeroShotModel | HierarchicalSC | Predictor,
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

    :param model: a zero-shot agent (``infer_task`` and ``predict(obs_and_task)``), or a
        :class:`~sb3_sc.planning.HierarchicalSC`, given each task by ``set_reward`` in turn; any other
        ``predict`` (e.g. the experiment grid's oracle and random references) with ``conditions`` for every
        task (an empty one: it acts on the plain observation)
    :param conditions: task -> task vector (or goal, for GoalTD3) to use instead of inferring one
    :param keep_observations: also return each task's task vector (``"condition"``), the
        observations of its episodes (``"observations"``: one (T + 1, obs_dim) array per episode, from
        the reset observation on) and whether each episode reached the goal (``"reached"``)

    Episodes start from the env's standard reset (the four-room maze: the URLB start in the top-left
    room; the gymnasium-robotics mazes: anywhere in the free space). Episode ``j`` of every task resets with
    ``seed + j``: each task, and each agent evaluated at the seed (the grid's oracle, one task per job, too), starts
    from the same states. All (task, episode) pairs run in lockstep, one batched ``predict`` per step (one task at
    a time for a HierarchicalSC, which holds one task).

    :return: per task ``{"return": mean episode return, "returns": [...], "success": fraction of
        episodes that came within the task's tolerance bound of the goal at some step (goal tasks only:
        the four-room maze's 0.03 for its evaluation goals and 0.015 for its reach targets, the
        gymnasium-robotics mazes' 0.45; else None)}``
    """
    domain = sc_envs.domain_of(env_id)
    success_fns = {task: sc_envs.success_fn(domain, task) for task in tasks}
    owners = np.repeat(np.arange(len(tasks)), n_episodes)
    args = (env_id, list(tasks), success_fns, owners, n_reward_samples, seed, conditions, keep_observations,
            progress_bar)
    if isinstance(model, HierarchicalSC):
        vectors, episodes = _run_hierarchical(model, *args)
    else:
        vectors, episodes = _run_conditioned(model, *args)
    results: dict[str, dict[str, Any]] = {}
    for t, task in enumerate(tasks):
        mine = owners == t
        results[task] = {"return": float(episodes.returns[mine].mean()), "returns": episodes.returns[mine].tolist(),
                         "success": None if success_fns[task] is None else float(episodes.reached[mine].mean())}
        if keep_observations:
            results[task]["condition"] = vectors[t]
            results[task]["reached"] = episodes.reached[mine].tolist()
            results[task]["observations"] = [episodes.observations[i] for i in np.flatnonzero(mine)]
    return results


def _run_hierarchical(agent: HierarchicalSC, env_id: str, tasks: list[str], success_fns: dict[str, Any],
                      owners: np.ndarray, n_reward_samples: int, seed: int, conditions: dict[str, np.ndarray] | None,
                      keep_observations: bool, progress_bar: bool) -> tuple[list[np.ndarray], Episodes]:
    """A planning agent holds one task: each task's reward set in turn, its episodes run together."""
    if conditions:
        raise ValueError("a HierarchicalSC infers its own task from reward samples (set_reward); "
                         "conditions= are for conditioned models")
    vectors, parts = [], []
    for task in tasks:
        vectors.append(agent.set_reward(*reward_samples(agent.model.dataset, task, n_reward_samples, seed)))
        n = int((owners == tasks.index(task)).sum())
        parts.append(rollout([gym.make(env_id, task=task) for _ in range(n)],
                             lambda obs, start: agent.predict(obs, episode_start=start)[0], seed,
                             [success_fns[task]] * n, keep_observations, progress_bar))
    return vectors, Episodes(np.concatenate([p.returns for p in parts]), np.concatenate([p.reached for p in parts]),
                             [o for p in parts for o in p.observations])


def _run_conditioned(model: ZeroShotModel | Predictor, env_id: str, tasks: list[str], success_fns: dict[str, Any],
                     owners: np.ndarray, n_reward_samples: int, seed: int, conditions: dict[str, np.ndarray] | None,
                     keep_observations: bool, progress_bar: bool) -> tuple[list[np.ndarray], Episodes]:
    """A conditioned model acts on [obs, condition]: every (task, episode) pair in one lockstep batch."""
    given = [(conditions or {}).get(task) for task in tasks]
    # a task given no condition is inferred: by a zero-shot model (the references are given every task's)
    vectors = [v if v is not None else infer_from_dataset(cast(ZeroShotModel, model), t, n_reward_samples, seed)
               for t, v in zip(tasks, given)]
    cond = np.stack([vectors[t] for t in owners])
    envs = [gym.make(env_id, task=tasks[t]) for t in owners]
    n_episodes = len(owners) // len(tasks)  # owners: each task's pairs in a row, as many per task
    resets = [seed + j for _ in tasks for j in range(n_episodes)]  # episode j of every task: seed + j
    episodes = rollout(envs, lambda obs, start: model.predict(np.concatenate([obs, cond], -1), deterministic=True)[0],
                       resets, [success_fns[tasks[t]] for t in owners], keep_observations, progress_bar)
    return vectors, episodes


EnvFactory = Callable[[], gym.Env]


def evaluate_on_env(agent: ZeroShotModel | HierarchicalSC | Predictor | None, make_env: EnvFactory,
                    reward_of: Callable[[np.ndarray], np.ndarray] | None = None, n_episodes: int = 10,
                    n_reward_samples: int = 10_000, online: bool | None = None, seed: int = 0,
                    reset_seeds: Sequence[int] | None = None, progress_bar: bool = False) -> dict[str, Any]:
    """Zero-shot episodes on any Gymnasium env, through :class:`~sb3_sc.wrappers.ZeroShotWrapper`.

    The task is ``reward_of`` (a reward function of next observations; the return is then summed from
    it, not from the env's reward) where given; else a goal env's own goal at every reset; else the
    env's own reward, as the dataset recorded it at collection (``online=True``: as the env returns
    it while the agent acts, with count-based optimism). Episode ``i`` resets with ``seed + i``, or with
    ``reset_seeds[i]`` (the same seed each time: the same goal and start, e.g. to watch online inference
    learn one goal over episodes; online inference on a goal env needs that one goal).

    :param agent: a zero-shot model or a :class:`~sb3_sc.planning.HierarchicalSC`; any other SB3-style policy
        (``predict``) acts on the env's own observations (e.g. an oracle trained on the task); None: uniform
        random actions
    :param make_env: makes the env (flat Box observations, e.g. :func:`~sb3_sc.common.envs.make_env`)
    :return: ``{"return", "returns", "success"}`` (success: the share of episodes in which the env's
        ``info["success"]`` or ``info["is_success"]`` was true at some step; None if it reports neither),
        and ``"first_reward_episode"`` / ``"first_success_episode"``: the 1-based episode in which a
        reward first rose above the smallest one before it (a sparse reward's first reward) and of the
        first success (None: never); ``"task"``: what the episodes scored, ``"reward_of"``, ``"goals"`` (a goal
        env's own goal at every reset) or ``"own reward"``; ``"reward_parts"``: the mean episode sum of each
        number the env reports as ``info["reward_*"]`` (:func:`reward_parts`; e.g. MuJoCo's ``reward_dist``
        and ``reward_ctrl``: where a zero-shot return falls short, which part of the reward it lost), an
        episode in which a part never appears counting 0 for it; empty if the env reports none;
        ``"reward_fit"``: for an SC or SF model on a fixed task (``reward_of`` or the recorded reward), the R^2
        of its features' fit of the reward samples (:meth:`~sb3_sc.sctd3.SCTD3.reward_fit`), else None
    """
    env = make_env()
    goals = has_goals(env)
    seeds = list(reset_seeds) if reset_seeds is not None else [seed + i for i in range(n_episodes)]
    if len(seeds) != n_episodes:
        raise ValueError(f"{len(seeds)} reset seeds for {n_episodes} episodes")
    if online and goals and len(set(seeds)) > 1:
        raise ValueError("online inference on a goal env carries its reward statistics from one episode to the next, "
                         "so its episodes must share one goal: pass reset_seeds that repeat one seed, or online=False "
                         "to hand each episode its own goal")
    fit = None  # how much of the task the model's features express (a fixed task only)
    if isinstance(agent, HierarchicalSC) or hasattr(agent, "infer_task"):
        model = cast(ZeroShotModel, agent.model if isinstance(agent, HierarchicalSC) else agent)
        samples = None  # a fixed task's reward samples, relabelled once: for the fit and for the wrapper
        if model.dataset is not None and (reward_of is not None or not (online or goals)):
            samples = reward_samples(model.dataset, reward_of, n_reward_samples, seed)
            if reward_of is None and np.ptp(samples[1]) == 0:
                raise ValueError(f"the dataset recorded the same reward ({samples[1][0]}) for every sampled "
                                 "transition: nothing to infer the env's own reward from; pass a reward function "
                                 "(reward_of=, --reward MODULE:FUNCTION) or infer it online")
        if isinstance(model, SCTD3) and samples is not None:
            fit = model.reward_fit(*samples)
        env = ZeroShotWrapper(env, cast(ZeroShotModel | HierarchicalSC, agent), samples=samples,
                              reward_of=reward_of if samples is None else None, n_reward_samples=n_reward_samples,
                              online=online, seed=seed)
    env.action_space.seed(seed)
    returns, successes, rewarded = [], [], []
    parts: list[dict[str, float]] = []  # per episode: the sum of each info["reward_*"]
    lowest = np.inf  # the smallest reward so far, over all episodes
    for episode in tqdm(range(n_episodes), desc="episodes", disable=not progress_bar):
        obs, _ = env.reset(seed=seeds[episode])
        total, success, positive, done, start = 0.0, None, False, False, True
        parts.append({})
        while not done:
            if agent is None:
                action = env.action_space.sample()
            else:
                action = agent.predict(obs, episode_start=np.array([start]), deterministic=True)[0]
            obs, reward, terminated, truncated, info = env.step(action)
            start, done = False, terminated or truncated
            if reward_of is not None:
                seen = (env.model_observation if isinstance(env, ZeroShotWrapper) else
                        dict_observation(obs)[0] if isinstance(obs, Mapping) else np.asarray(obs, np.float32))
                reward = float(np.asarray(reward_of(seen[None])).reshape(-1)[0])
            total += float(reward)
            positive |= lowest < float(reward)
            lowest = min(lowest, float(reward))
            for key, value in reward_parts(info).items():
                parts[-1][key] = parts[-1].get(key, 0.0) + value
            reported = info.get("success", info.get("is_success"))
            if reported is not None:
                success = bool(success) or bool(reported)
        returns.append(total)
        successes.append(success)
        rewarded.append(positive)
    env.close()
    reported = [s for s in successes if s is not None]
    return {"return": float(np.mean(returns)), "returns": returns,
            "success": float(np.mean(reported)) if reported else None,
            "first_reward_episode": _first(rewarded), "first_success_episode": _first(successes),
            "task": "reward_of" if reward_of is not None else "goals" if goals else "own reward",
            "reward_parts": {key: float(np.mean([sums.get(key, 0.0) for sums in parts]))
                             for key in sorted(set().union(*parts))},
            "reward_fit": fit}


def reward_parts(info: dict[str, Any]) -> dict[str, float]:
    """The numbers an env reports as ``info["reward_<part>"]`` (MuJoCo's ``reward_dist``, ``reward_ctrl``, ...):
    numeric scalars only, and not sb3-sc's own ``reward_approx`` (:class:`~sb3_sc.wrappers.ClusterRewardWrapper`)."""
    parts = {}
    for key, value in info.items():
        number = np.asarray(value)
        if key.startswith("reward_") and key != APPROX_REWARD_KEY and number.ndim == 0 and number.dtype.kind in "fiu":
            parts[key] = float(number)
    return parts


def _first(flags: Sequence[bool | None]) -> int | None:
    return next((i + 1 for i, flag in enumerate(flags) if flag), None)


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
                                                          self.model.condition_dim))
        self.eval_env.close()  # the plain task env SB3's __init__ needed, replaced by the conditioned one
        self.eval_env = DummyVecEnv([make])
        super()._init_callback()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            w = infer_from_dataset(cast(ZeroShotModel, self.model), self.task_name, self.n_reward_samples, self.seed)
            self.eval_env.env_method("set_task", w)
            self.eval_env.seed(self.seed)  # every evaluation from the same starts: checkpoints compare on them
        return super()._on_step()
