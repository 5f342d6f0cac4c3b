"""Gymnasium wrappers for task-conditioned agents."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, SupportsFloat, cast

import gymnasium as gym
import numpy as np
import torch

from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.envs import has_goals
from sb3_sc.common.observations import GOAL_KEYS, TASK_KEY, dict_observation
from sb3_sc.common.protocols import ClusteredModel, ZeroShotModel
from sb3_sc.common.tasks import normalize_task, optimistic_cluster_task
from sb3_sc.planning import HierarchicalSC

APPROX_REWARD_KEY = "reward_approx"  # ClusterRewardWrapper's info key: phi(s') . w, the model's reward


class TaskConditionedObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Observation becomes ``[obs, w]``; w is fixed by :meth:`set_task` or resampled on the
    sqrt(d) sphere at each reset. With it, SB3's ``evaluate_policy(model, env)`` works for a
    task-conditioned model, and any SB3 algorithm can learn task-conditioned.

    :param task_dim: d
    :param task: a fixed task (d,), or None to resample at each reset
    """

    def __init__(self, env: gym.Env, task_dim: int, task: np.ndarray | None = None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, task_dim=task_dim, task=task)  # env.spec can remake it
        gym.ObservationWrapper.__init__(self, env)
        box = env.observation_space
        if not isinstance(box, gym.spaces.Box) or len(box.shape) != 1:
            raise ValueError(f"TaskConditionedObservation needs a flat Box observation space, got {box}")
        self.task_dim = task_dim
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (box.shape[0] + task_dim,), np.float32)
        self.fixed_task: np.ndarray | None = None
        self.task = np.zeros(task_dim, np.float32)
        if task is not None:
            self.set_task(task)

    def set_task(self, task: np.ndarray | None) -> None:
        """Fix the task (None: resample at every reset)."""
        if task is not None:
            task = np.asarray(task, np.float32)
            if task.shape != (self.task_dim,):
                raise ValueError(f"task must have shape ({self.task_dim},), got {task.shape}")
            self.task = task
        self.fixed_task = task

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(**kwargs)
        if self.fixed_task is None:
            g = self.np_random.standard_normal(self.task_dim)
            self.task = (np.sqrt(self.task_dim) * g / np.linalg.norm(g)).astype(np.float32)
        return self.observation(obs), info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(observation, np.float32), self.task])


class ClusterRewardWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds ``info["cluster"]`` and ``info["reward_approx"]`` = phi(s') . w for a trained SCTD3.

    :param model: a trained :class:`~sb3_sc.sctd3.SCTD3` (``cluster`` needs a clustered model)
    :param task: with a task, the reward becomes phi(s') . w (the cluster-approximated reward);
        without, the env's reward is kept and ``reward_approx`` uses ``model.task`` if set
    """

    def __init__(self, env: gym.Env, model: ClusteredModel, task: np.ndarray | None = None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, model=model, task=task, _disable_deepcopy=True)  # no model copy
        gym.Wrapper.__init__(self, env)
        self.model = model
        self.task = None if task is None else np.asarray(task, np.float32)
        if self.task is not None and self.task.shape != (model.condition_dim,):
            raise ValueError(f"task must have shape ({model.condition_dim},), got {self.task.shape}")

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.model.clustered:
            info["cluster"] = int(self.model.cluster(obs)[0])
        w = self.task if self.task is not None else self.model.task
        if w is not None:
            info[APPROX_REWARD_KEY] = float(self.model.features(obs)[0] @ w)
            if self.task is not None:
                reward = info[APPROX_REWARD_KEY]
        return obs, reward, terminated, truncated, info


class ZeroShotWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Makes a pre-trained zero-shot agent act on *the env's own reward*, with no training: observations
    carry its task w, so ``model.predict(obs)`` and SB3's ``evaluate_policy(model, wrapped)`` act zero-shot.

    Where w comes from:

    - ``samples`` or ``reward_of``: inferred once by the model's ``infer_task`` (Eq. 10 for SC) and fixed.
    - a *goal env* (one with ``compute_reward`` and a ``desired_goal``, as a Dict observation or
      through :class:`~sb3_sc.common.envs.GoalObservation`), by default: at every reset (and whenever
      a continuing task draws a new goal), from the episode's own goal: the env's ``compute_reward``
      of that goal on ``n_reward_samples`` of the achieved goals that the model's dataset stores (data
      collected through ``GoalObservation``).
    - otherwise (or with ``online=True``), online from the rewards the env returns: every step adds
      r(s') to the statistics of the cluster of s', and w is Eq. (10) with R-max's optimistic start
      (:func:`~sb3_sc.common.tasks.optimistic_cluster_task`): a cluster never seen looks better than
      any seen one, so the agent goes to look for a sparse reward; once it has seen every cluster, or a
      whole episode has passed without a cluster first entered (:attr:`exploring`), w is the plain
      per-cluster means (``optimism=0``: the plain means from the start, which with the same samples equal
      ``infer_task``'s). The statistics carry over between episodes until :meth:`reset_task`.
      Online inference needs a clustered SCTD3: SF's least squares and FB's E[r B] are no per-cluster means.

    Observations become ``[obs, w]`` (float32 Box) for a flat Box env, or for a Dict env of 1-D Boxes
    the env's Dict with a ``"task"`` entry; the model sees the non-goal keys (:func:`dict_observation`).
    A :class:`~sb3_sc.planning.HierarchicalSC` holds its task itself: its observations stay the env's
    (a flat Box), and its task is set at each reset (``set_reward`` on the goal's samples, ``set_task``
    online, and again online whenever a cluster is first entered, the best cluster changes or exploring ends:
    while :attr:`exploring`, it heads for the nearest unseen cluster as to a place, ``set_task(w, kind="place")``),
    so ``evaluate_policy(agent, wrapped)`` evaluates the planning agent (one env per agent).

    :param model: a trained zero-shot model (:class:`~sb3_sc.sctd3.SCTD3`, :class:`~sb3_sc.fb.FBTD3`,
        :class:`~sb3_sc.goal.GoalTD3`, whose condition is a goal) on this env's observations, or a
        :class:`~sb3_sc.planning.HierarchicalSC`
    :param samples: ``(next_observations, rewards)`` of the reward to act on
    :param reward_of: reward function of next observations (N, obs_dim) -> (N,), applied to
        ``n_reward_samples`` transitions of the model's dataset
    :param n_reward_samples: dataset transitions relabelled (``reward_of`` or the episode's goal)
    :param online: True: online inference also on a goal env; None: online where w has no other source
    :param optimism: online: how much a cluster never seen is worth above the best seen mean, as a share
        of the spread of the means
    :param seed: seeds the choice of the relabelled transitions
    """

    def __init__(self, env: gym.Env, model: ZeroShotModel | HierarchicalSC,
                 samples: tuple[np.ndarray, np.ndarray] | None = None,
                 reward_of: Callable[[np.ndarray], np.ndarray] | None = None, n_reward_samples: int = 10_000,
                 online: bool | None = None, optimism: float = 0.5, seed: int = 0) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, model=model, samples=samples, reward_of=reward_of,  # as given
                                                 n_reward_samples=n_reward_samples, online=online,
                                                 optimism=optimism, seed=seed, _disable_deepcopy=True)
        gym.Wrapper.__init__(self, env)
        fixed = samples is not None or reward_of is not None
        if samples is not None and reward_of is not None:
            raise ValueError("pass samples=(next_observations, rewards) or reward_of=, not both")
        if online and fixed:
            raise ValueError("online=True infers w from the env's rewards: pass neither samples= nor reward_of=")
        if optimism < 0:
            raise ValueError(f"optimism must be >= 0, got {optimism}")
        self.agent = model
        self.model: ZeroShotModel = model.model if isinstance(model, HierarchicalSC) else model
        self.task_dim = self.model.condition_dim
        self.n_reward_samples, self.optimism, self.seed = n_reward_samples, optimism, seed
        self.observation_space = self._task_space(env.observation_space, self.model.obs_dim)
        self.mode = "fixed" if fixed else "online" if online or not has_goals(env) else "goal"
        if online is False and self.mode == "online":
            raise ValueError("online=False: w needs samples=, reward_of= or a goal env (compute_reward and a "
                             "desired_goal)")
        self._counts: np.ndarray | None = None
        self._patience = (env.spec.max_episode_steps if env.spec is not None else None) or 1000  # see exploring
        self.task = np.zeros(self.task_dim, np.float32)
        self.model_observation = np.zeros(self.model.obs_dim, np.float32)  # the last one, as the model reads it
        if self.mode == "online":
            if not getattr(self.model, "clustered", False):
                raise ValueError(f"online task inference needs a clustered SCTD3 (Eq. 10: a per-cluster mean); "
                                 f"{type(self.model).__name__} infers its task otherwise (SF: least squares, FB: "
                                 "the mean of r B(s'), GoalTD3: the best state): pass samples=(next_observations, "
                                 "rewards) or reward_of=")
            self.reset_task()
        elif self.mode == "fixed":
            if reward_of is not None:
                samples = reward_samples(self.model.dataset, reward_of, n_reward_samples, seed)
            assert samples is not None
            if len(samples) != 2:
                raise ValueError("samples must be a pair (next_observations, rewards)")
            self._samples = samples
            self._infer(*samples)

    @property
    def planning(self) -> bool:
        """Whether the agent is a :class:`~sb3_sc.planning.HierarchicalSC` (its observations carry no task)."""
        return isinstance(self.agent, HierarchicalSC)

    def _task_space(self, space: gym.Space, obs_dim: int) -> gym.Space:
        """The observation space with the task added; checks that the model reads ``space``."""
        def flat_box(s: gym.Space) -> bool:
            return isinstance(s, gym.spaces.Box) and len(s.shape) == 1

        task_box = gym.spaces.Box(-np.inf, np.inf, (self.task_dim,), np.float32)
        if flat_box(space):
            dims = int(np.prod(cast(gym.spaces.Box, space).shape))
            out: gym.Space = space if self.planning else gym.spaces.Box(-np.inf, np.inf, (dims + self.task_dim,),
                                                                          np.float32)
        elif isinstance(space, gym.spaces.Dict) and all(flat_box(s) for s in space.spaces.values()):
            if self.planning:
                raise ValueError("a HierarchicalSC acts on flat Box observations: wrap a Dict env in GoalObservation "
                                 "(sb3_sc.make_env does)")
            if TASK_KEY in space.spaces:
                raise ValueError(f"the env's Dict observation already has a {TASK_KEY!r} key")
            dims = sum(int(np.prod(cast(gym.spaces.Box, s).shape)) for k, s in space.spaces.items()
                       if k not in GOAL_KEYS)
            out = gym.spaces.Dict({**space.spaces, TASK_KEY: task_box})
        else:
            raise ValueError(f"ZeroShotWrapper needs a flat Box or a Dict of flat Boxes observation space, got {space}")
        if dims != obs_dim:
            raise ValueError(f"the env's observations have dim {dims} (goal keys left out), the model's {obs_dim}")
        return out

    @property
    def online(self) -> bool:
        """Whether w is inferred from the env's rewards."""
        return self.mode == "online"

    @property
    def _source(self) -> str:
        return "set per goal (the goal env's desired_goal)" if self.mode == "goal" else "fixed (samples= or reward_of=)"

    @property
    def cluster_counts(self) -> np.ndarray:
        """(d,) int: the steps whose next state fell in each cluster since the last :meth:`reset_task` (online)."""
        if self._counts is None:
            raise ValueError(f"the task is {self._source}, not online: there are no online cluster counts")
        return self._counts

    def reset_task(self) -> None:
        """Forget the rewards seen so far (online inference only)."""
        if not self.online:
            raise ValueError(f"the task is {self._source}, not online: wrap the env again for another reward")
        self._counts = np.zeros(self.task_dim, np.int64)
        self._reward_sums = np.zeros(self.task_dim, np.float64)
        self._since_new_cluster = 0
        self._update_task()

    def _infer(self, next_observations: np.ndarray, rewards: np.ndarray) -> None:
        """w from reward samples: the planning agent's ``set_reward`` or the model's ``infer_task``."""
        if isinstance(self.agent, HierarchicalSC):
            self.task = np.asarray(self.agent.set_reward(next_observations, rewards), np.float32)
        else:
            self.task = np.asarray(self.model.infer_task(next_observations, rewards), np.float32)

    def _observe(self, next_obs: np.ndarray, reward: float) -> bool:
        """Add r(s') to the statistics of the cluster of s'; whether that cluster was entered for the first time."""
        in_cluster = cast(ClusteredModel, self.model).features(next_obs)[0] > 0  # online: SC, phi(s') one-hot
        new = bool((in_cluster & (self.cluster_counts == 0)).any())
        self._since_new_cluster = 0 if new else self._since_new_cluster + 1
        self._counts = self.cluster_counts + in_cluster
        self._reward_sums += in_cluster * reward
        return new

    @property
    def exploring(self) -> bool:
        """Online: whether the clusters not yet seen are still worth a look, i.e. some cluster was first entered
        within the last episode's worth of steps (the env's ``max_episode_steps``, else 1000). After a whole
        episode without one, the unseen ones are taken as out of the agent's reach and w is the plain means,
        until a cluster is first entered again."""
        if not self.online:
            return False
        return self._since_new_cluster < self._patience and bool((self.cluster_counts == 0).any())

    def _update_task(self) -> None:
        """w from the online statistics: Eq. (10), with optimism while :attr:`exploring`, normalised."""
        w = optimistic_cluster_task(torch.as_tensor(self.cluster_counts), torch.as_tensor(self._reward_sums),
                                    self.optimism if self.exploring else 0.0)
        self.task = normalize_task(w, center=True).numpy().astype(np.float32)

    def _set_goal(self, goal: np.ndarray) -> None:
        """w from ``goal``: the env's ``compute_reward`` of it on the dataset's achieved goals."""
        dataset = self.model.dataset
        if dataset is None:
            raise ValueError("zero-shot inference needs the model's dataset (pass dataset= to the model or load)")
        compute_reward = self.env.unwrapped.compute_reward  # type: ignore[attr-defined]
        self._goal = goal
        self._infer(*dataset.goal_reward_samples(compute_reward, goal, self.n_reward_samples, self.seed))

    def _plan_online(self) -> None:
        """The planning agent on the online w: while :attr:`exploring`, the unseen clusters are places to reach."""
        assert isinstance(self.agent, HierarchicalSC)
        self.agent.set_task(self.task, kind="place" if self.exploring else None)

    def _episode_goal(self, observation: Any, info: dict[str, Any]) -> np.ndarray:
        goal = observation["desired_goal"] if isinstance(observation, Mapping) else info.get("desired_goal")
        if goal is None:
            raise ValueError("the goal env's reset reported no desired_goal (in a Dict observation, or in info "
                             "through GoalObservation)")
        return np.asarray(goal, np.float64)

    def _model_observation(self, observation: Any) -> np.ndarray:
        if isinstance(observation, Mapping):
            return dict_observation(observation)[0]
        return np.asarray(observation, np.float32)

    def observation(self, observation: Any) -> Any:
        """``observation`` with the current task: ``[obs, w]``, the Dict with a ``"task"`` entry, or (planning
        agent) the env's own."""
        if self.planning:
            return observation
        if isinstance(observation, Mapping):
            return {**observation, TASK_KEY: self.task.copy()}
        return np.concatenate([np.asarray(observation, np.float32), self.task])

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        self.model_observation = self._model_observation(obs)
        if self.mode == "goal":
            self._set_goal(self._episode_goal(obs, info))
        elif isinstance(self.agent, HierarchicalSC):  # it holds one task: ours again, were it shared
            if self.online:
                self._plan_online()
            else:
                self._infer(*self._samples)
        return self.observation(obs), info

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.model_observation = self._model_observation(obs)
        if self.mode == "goal" and not np.array_equal(goal := self._episode_goal(obs, info), self._goal):
            self._set_goal(goal)  # a continuing task drew a new goal
        if self.online:
            best, exploring = int(np.argmax(self.task)), self.exploring
            new = self._observe(self.model_observation, float(reward))
            self._update_task()
            if isinstance(self.agent, HierarchicalSC) and (
                    new or int(np.argmax(self.task)) != best or self.exploring != exploring):
                self._plan_online()  # re-plan: a cluster first entered, a new best, or exploring over
        return self.observation(obs), reward, terminated, truncated, info

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """The wrapped goal env's ``compute_reward`` (SB3's ``check_env`` and HER call it on the outer wrapper)."""
        return self.env.unwrapped.compute_reward(achieved_goal, desired_goal, info)  # type: ignore[attr-defined]
