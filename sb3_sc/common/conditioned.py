"""TD3 whose actor is conditioned on a vector (a task w or a goal g), trained offline or online.

Shared by :class:`~sb3_sc.sctd3.SCTD3` and :class:`~sb3_sc.goal.GoalTD3`: an offline ``learn()``
where one timestep is one gradient step on batches drawn from an :class:`OfflineDataset` (the
env is only reset, never stepped), an online reward-free ``learn()`` when no dataset is given,
``predict`` with the conditioning vector appended, NaN/inf detection, atomic saves and a saved
reference to the dataset.
"""

from __future__ import annotations

import io
import os
import pathlib
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar, cast

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import update_learning_rate

from sb3_sc.common.buffers import OfflineReplayBuffer
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.networks import ConditionedActor
from sb3_sc.common.observations import dict_observation
from sb3_sc.common.options import Change, Deprecated, Moved, check_keys, rename_policy_kwargs, upgrade
from sb3_sc.common.policies import ConditionedPolicy
from sb3_sc.common.sampler import TransitionBatch, TransitionSampler

SelfConditionedTD3 = TypeVar("SelfConditionedTD3", bound="ConditionedTD3")


ONLINE_OPTIONS: dict[str, Any] = {"buffer_size": 1_000_000, "learning_starts": 1_000, "train_freq": 1,
                                  "gradient_steps": 1, "action_noise": None, "stats_window_size": 100}
"""``online_kwargs`` keys and defaults: SB3's TD3 options of online collection (``action_noise`` None: Gaussian,
sigma 0.2)."""
OFFLINE_LOG_INTERVAL = 1_000  # gradient steps between two logger dumps of an offline learn()

BASE_CHANGES: dict[str, Change] = {
    **{name: Moved("online_kwargs", name, " (they apply to online learning only)") for name in ONLINE_OPTIONS},
    "policy_delay": Deprecated("the actors update at every gradient step (the paper's); it goes in the next release"),
    "log_interval_steps": Deprecated("pass learn(log_interval=...) (gradient steps, offline); it goes in the next "
                                     "release"),
}


class ConditionedTD3(TD3):
    """Base of the zero-shot agents. Subclasses define :meth:`_condition_dim`, :meth:`_gradient_step`
    and :meth:`_exploration_condition`.

    The arguments SB3's ``TD3`` has mean what they mean there, with the paper's defaults where it
    differs: ``tau=0.01``, target smoothing ``target_policy_noise=0.2`` clipped at ``target_noise_clip=0.3``
    (controllable_agent's), and the actors (with the Polyak updates) at every gradient step. The target action
    is the online actor's at s' (controllable_agent's; there is no actor target). Offline, the replay buffer
    is the dataset and every timestep is one gradient step.

    :param dataset: reward-free offline data; with it ``learn()`` is offline
    :param precision: ``"fp32"``, or ``"bf16"``: bfloat16 autocast of the gradient steps with fp32
        master weights and optimiser states (fast on CPUs with AMX and on recent GPUs, at the paper's sizes)
    :param online_kwargs: SB3's options of online collection, for ``learn()`` without a dataset:
        ``buffer_size`` (1M), ``learning_starts`` (1,000), ``train_freq`` (1), ``gradient_steps`` (1),
        ``action_noise`` (Gaussian, sigma 0.2), ``stats_window_size`` (100); refused with a dataset
    """

    condition_name: ClassVar[str] = "task"
    observation_space: gym.spaces.Box
    action_space: gym.spaces.Box
    policy_class: type[ConditionedPolicy]
    # SB3's TD3 declares these as its TD3Policy and Actor, which ours do not derive from
    policy: ConditionedPolicy  # type: ignore[assignment]
    actor: ConditionedActor  # type: ignore[assignment]
    _dataset: OfflineDataset | None  # behind the dataset property

    def __init__(
        self,
        policy: str | type,
        env: GymEnv | str | None,
        dataset: OfflineDataset | None = None,
        learning_rate: float | Schedule = 3e-4,
        batch_size: int = 256,
        tau: float = 0.01,
        gamma: float = 0.99,
        target_policy_noise: float = 0.2,
        target_noise_clip: float = 0.3,
        precision: str = "fp32",
        online_kwargs: dict[str, Any] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: torch.device | str = "auto",
        _init_setup_model: bool = True,
        **deprecated: Any,
    ) -> None:
        options = upgrade(type(self).__name__, deprecated, BASE_CHANGES, {"online_kwargs": online_kwargs})
        if options.get("policy_delay", 1) < 1:
            raise ValueError(f"policy_delay must be >= 1, got {options['policy_delay']}")
        self.check_base_options(type(self).__name__, dataset is not None, batch_size, tau, gamma, precision,
                                options["online_kwargs"])
        online = {**ONLINE_OPTIONS, **(options["online_kwargs"] or {})}
        super().__init__(
            policy, env,  # type: ignore[arg-type]  # SB3's TD3 types env without None, but load() passes None
            learning_rate=learning_rate, buffer_size=online["buffer_size"], learning_starts=online["learning_starts"],
            batch_size=batch_size, tau=tau, gamma=gamma, train_freq=online["train_freq"],
            gradient_steps=online["gradient_steps"], action_noise=online["action_noise"],
            policy_delay=options.get("policy_delay", 1), target_policy_noise=target_policy_noise,
            target_noise_clip=target_noise_clip, stats_window_size=online["stats_window_size"],
            tensorboard_log=tensorboard_log, policy_kwargs=rename_policy_kwargs(type(self).__name__, policy_kwargs),
            verbose=verbose, seed=seed, device=device, _init_setup_model=False,
        )
        self.dataset_path: str | None = None  # set by _setup_model from the dataset's folder
        self.dataset = dataset
        self.precision = precision
        self.log_interval_steps = options.get("log_interval_steps", OFFLINE_LOG_INTERVAL)
        self.sampler: TransitionSampler | None = None
        self._exploration: np.ndarray | None = None
        if _init_setup_model:
            self._setup_model()

    @staticmethod
    def check_base_options(owner: str, offline: bool, batch_size: int, tau: float, gamma: float, precision: str,
                           online_kwargs: dict[str, Any] | None) -> None:
        """The checks of the options every zero-shot agent has, before anything is built.

        :raises ValueError: naming the option and what it must be
        """
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if not 0.0 <= tau <= 1.0:
            raise ValueError(f"tau must be in [0, 1], got {tau}")
        if not 0.0 < gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1), got {gamma}")
        if precision not in ("fp32", "bf16"):
            raise ValueError(f"precision must be 'fp32' or 'bf16', got {precision!r}")
        online = check_keys(owner, "online_kwargs", online_kwargs, ONLINE_OPTIONS)
        if offline and online_kwargs:
            raise ValueError(f"online_kwargs ({', '.join(online_kwargs)}) do not apply offline: the replay buffer is "
                             "the dataset and every timestep is a gradient step (leave them unset, or learn online "
                             "without dataset=)")
        if online["learning_starts"] < 0 or online["buffer_size"] < 1:
            raise ValueError(f"online_kwargs: buffer_size must be >= 1 and learning_starts >= 0, got "
                             f"{online['buffer_size']} and {online['learning_starts']}")

    # --- to be defined by subclasses -------------------------------------------------------

    def _condition_dim(self) -> int:
        raise NotImplementedError

    def _policy_kwargs(self) -> dict[str, Any]:
        """Constructor arguments the algorithm passes to its policy (beside ``policy_kwargs``)."""
        raise NotImplementedError

    def _gradient_step(self, batch: TransitionBatch) -> dict[str, torch.Tensor]:
        """One update of every network on ``batch``; returns scalar tensors to log under ``train/``."""
        raise NotImplementedError

    def _exploration_condition(self, n: int) -> np.ndarray:
        """(n, cond_dim) conditioning vectors for online exploration, resampled per episode."""
        raise NotImplementedError

    def _offline(self) -> bool:
        """Whether the model learns from a dataset (given, or the folder a loaded model names)."""
        return self._dataset is not None or self.dataset_path is not None

    def _n_step(self) -> int:
        """States after s that each batch carries, for n-step targets (1: none)."""
        return 1

    def _offline_options(self) -> list[str]:
        """The options set that only offline batches can honour (they carry the states after s')."""
        return [f"n-step targets ({self._n_step()} steps)"] if self._n_step() > 1 else []

    # --- model setup -----------------------------------------------------------------------

    @property
    def obs_dim(self) -> int:
        return int(np.prod(self.observation_space.shape))

    @property
    def condition_dim(self) -> int:
        """The dimension of the vector appended to the observation: the task's d, or the goal's obs_dim."""
        return self._condition_dim()

    def _check_dataset(self) -> None:
        data = self.dataset
        assert data is not None
        obs_dim, act_dim = data.observation_rows.shape[1], data.action_rows.shape[1]
        if obs_dim != self.obs_dim or act_dim != int(np.prod(self.action_space.shape)):
            raise ValueError(f"dataset {data} has obs dim {obs_dim} and action dim {act_dim}; the env has "
                             f"{self.observation_space.shape} and {self.action_space.shape}")
        envs = getattr(self.env, "envs", None)
        domain = getattr(envs[0].unwrapped, "domain", None) if envs else None
        if data.domain is not None and domain is not None and data.domain != domain:
            raise ValueError(f"dataset domain {data.domain!r} does not match the env's domain {domain!r}")

    @property
    def dataset(self) -> OfflineDataset | None:
        """The offline data: the one given to the constructor or to :meth:`load`, or else read from the
        folder it was saved in when first used (None without either)."""
        if self._dataset is None and self.dataset_path is not None and pathlib.Path(self.dataset_path).exists():
            self._dataset = OfflineDataset.load(self.dataset_path)
        return self._dataset

    @dataset.setter
    def dataset(self, dataset: OfflineDataset | None) -> None:
        self._dataset = dataset

    def _upgrade_saved_options(self) -> None:
        """Move the options of a model saved by an earlier release (its loaded attributes) to where they live
        now (see ``changed_options``); the class's own options only, SB3's keep their attributes."""

    def _setup_model(self) -> None:
        self.policy_kwargs = rename_policy_kwargs(type(self).__name__, self.policy_kwargs, warn=False) or {}
        self._upgrade_saved_options()
        clash = sorted(set(self.policy_kwargs) & set(self._policy_kwargs()))
        if clash:
            raise ValueError(f"policy_kwargs['{clash[0]}'] is set by {type(self).__name__} from its own options: pass "
                             f"it to {type(self).__name__}(...), not in policy_kwargs")
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        cond_dim = self._condition_dim()
        self.conditioned_observation_space = gym.spaces.Box(-np.inf, np.inf, (self.obs_dim + cond_dim,), np.float32)
        if self._dataset is not None:
            self._use_dataset()
        elif self.dataset_path is None:  # online, into SB3's own buffer
            offline_only = self._offline_options()
            if offline_only:
                raise ValueError(f"{offline_only[0]} need a dataset: online batches are one-step, with no later "
                                 "states")
            self.replay_buffer = ReplayBuffer(self.buffer_size, self.observation_space, self.action_space,
                                              device=self.device, n_envs=self.n_envs, handle_timeout_termination=True)
        # else loaded without its dataset: no buffer until an offline learn() reads the dataset
        self.policy = self.policy_class(self.conditioned_observation_space, self.action_space, self.lr_schedule,
                                        **self._policy_kwargs(), **self.policy_kwargs).to(self.device)
        self._convert_train_freq()
        self._create_aliases()

    def _use_dataset(self) -> None:
        """Make the dataset the replay buffer (a view of its rows) and the tensor sampler that draws from it."""
        data = self.dataset
        assert data is not None  # the callers check
        self._check_dataset()
        if data.path is not None:  # the reference that save() keeps
            self.dataset_path = str(data.path)
        buffer = OfflineReplayBuffer(data, self.observation_space, self.action_space, device=self.device)
        self.replay_buffer = buffer
        self.buffer_size, self.learning_starts = buffer.buffer_size, 0
        self.sampler = TransitionSampler(buffer, seed=self.seed or 0, n_step=self._n_step())

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_dataset", "sampler", "actor", "critic", "critic_target",
                "actor_target", "_last_logs", "_log_sums", "_log_counts"]

    # --- training --------------------------------------------------------------------------

    def _sample_batch(self, batch_size: int) -> TransitionBatch:
        if self.sampler is not None:
            return self.sampler.sample(batch_size)
        assert self.replay_buffer is not None  # _setup_model creates it for online learning
        data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
        return TransitionBatch(data.observations, data.actions, data.next_observations,
                               1.0 - data.dones.squeeze(-1), data.next_observations)

    def _actor_due(self) -> bool:
        """Whether this gradient step also updates the actors and the targets: every ``policy_delay``-th
        (SB3's TD3 counts ``_n_updates`` from 1)."""
        return (self._n_updates + 1) % self.policy_delay == 0

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([optimizer for optimizer, _ in self.policy.optimizers()])
        # no cast cache: a step updates weights between forward passes, and a cached bf16 copy would be stale
        autocast = torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.precision == "bf16",
                                  cache_enabled=False)
        latest = self.__dict__.setdefault("_last_logs", {})
        sums, counts = self.__dict__.setdefault("_log_sums", {}), self.__dict__.setdefault("_log_counts", {})
        for _ in range(gradient_steps):
            with autocast:
                logs = self._gradient_step(self._sample_batch(batch_size))
            self._n_updates += 1
            self._check_finite(logs)
            latest.update(logs)
            for key, value in logs.items():
                sums[key] = sums[key] + value if key in sums else value
                counts[key] = counts.get(key, 0) + 1

    def _update_learning_rate(self, optimizers: list[torch.optim.Optimizer] | torch.optim.Optimizer) -> None:
        """SB3's: the scheduled learning rate at the current progress, each optimiser at the multiple of it
        that the policy gives (:meth:`ConditionedPolicy.optimizers`; the encoder's ``feature_lr_coef``)."""
        coefs = {id(optimizer): coef for optimizer, coef in self.policy.optimizers()}
        lr = self.lr_schedule(self._current_progress_remaining)
        self.logger.record("train/learning_rate", lr)
        for optimizer in optimizers if isinstance(optimizers, list) else [optimizers]:
            update_learning_rate(optimizer, lr * coefs.get(id(optimizer), 1.0))

    def _check_finite(self, logs: dict[str, torch.Tensor]) -> None:
        if logs and not bool(torch.isfinite(torch.stack([v.float() for v in logs.values()])).all()):
            bad = [k for k, v in logs.items() if not bool(torch.isfinite(v))]
            raise FloatingPointError(f"train/{bad[0]} is {float(logs[bad[0]])} at gradient step {self._n_updates}: "
                                     "training stopped (the last checkpoint is still valid)")

    def _record_logs(self) -> None:
        """Each logged value's mean over the gradient steps since the last dump (then forgotten)."""
        sums, counts = self.__dict__.get("_log_sums", {}), self.__dict__.get("_log_counts", {})
        for key, total in sums.items():
            self.logger.record(f"train/{key}", float(total) / counts[key])
        sums.clear()
        counts.clear()
        self.logger.record("train/n_updates", self._n_updates)

    def learn(self, total_timesteps: int, callback: MaybeCallback = None, log_interval: int | None = None,
              tb_log_name: str = "run", reset_num_timesteps: bool = True, progress_bar: bool = False) -> ConditionedTD3:
        """Offline with a dataset (one timestep = one gradient step), otherwise online TD3 collection.

        :param log_interval: offline: gradient steps between two logger dumps (1,000); online: SB3's, episodes (4)
        """
        if self.sampler is None and self.dataset_path is not None:  # loaded without its dataset
            if self.dataset is None:
                raise FileNotFoundError(f"the dataset this model learns from, {self.dataset_path}, is gone: "
                                        "pass dataset= to load()")
            self._use_dataset()
        if self.sampler is None:
            if self.action_noise is None:
                n_act = int(np.prod(self.action_space.shape))
                self.action_noise = NormalActionNoise(np.zeros(n_act), 0.2 * np.ones(n_act))
            self._exploration = self._exploration_condition(self.n_envs)
            return super().learn(total_timesteps, callback, log_interval or 4, tb_log_name, reset_num_timesteps,
                                 progress_bar)
        interval = log_interval or self.log_interval_steps
        total_timesteps, callback = self._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name,
                                                      progress_bar)
        callback.on_training_start(locals(), globals())
        while self.num_timesteps < total_timesteps:
            self.num_timesteps += 1  # then the progress and the gradient step, as after SB3's collection step
            self._update_current_progress_remaining(self.num_timesteps, self._total_timesteps)
            self.train(1, self.batch_size)
            if self.num_timesteps % interval == 0 or self.num_timesteps == total_timesteps:
                self._record_logs()
                self.logger.record("time/gradient_steps", self.num_timesteps)
                self.logger.dump(step=self.num_timesteps)
            if not callback.on_step():
                break
        callback.on_training_end()
        return self

    def _dump_logs(self) -> None:  # online learning: add the train/ keys to SB3's rollout logs
        self._record_logs()
        super()._dump_logs()

    def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1) -> tuple:
        plain = self._last_obs
        self._last_obs = self._conditioned(cast(np.ndarray, plain), self._exploration)  # Box spaces: never a dict
        try:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        finally:
            self._last_obs = plain

    def _store_transition(self, replay_buffer: ReplayBuffer, buffer_action: np.ndarray, new_obs: Any,
                          reward: np.ndarray, dones: np.ndarray, infos: list[dict]) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        if np.any(dones):  # one exploration task per episode
            assert self._exploration is not None  # set by learn() before collecting
            self._exploration[dones] = self._exploration_condition(int(np.sum(dones)))

    # --- acting ----------------------------------------------------------------------------

    def _conditioned(self, observation: np.ndarray | Mapping[str, Any],
                     condition: np.ndarray | torch.Tensor | None) -> np.ndarray:
        """``observation`` with ``condition`` appended; observations that already end in it pass through,
        and a Dict observation's ``"task"`` entry is its condition (ZeroShotWrapper on a Dict env)."""
        if isinstance(observation, Mapping):
            observation, own = dict_observation(observation)
            condition = own if own is not None else condition
        obs = np.asarray(observation, dtype=np.float32)
        cond_dim = self._condition_dim()
        if obs.shape[-1] == self.obs_dim + cond_dim:
            return obs
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(f"observation has last dim {obs.shape[-1]}: expected {self.obs_dim} (an env "
                             f"observation) or {self.obs_dim + cond_dim} (observation and {self.condition_name})")
        if condition is None:
            raise ValueError(f"no {self.condition_name}: pass {self.condition_name}= or call set_"
                             f"{self.condition_name}() first")
        cond = np.asarray(condition.detach().cpu() if isinstance(condition, torch.Tensor) else condition, np.float32)
        if cond.shape[-1] != cond_dim:
            raise ValueError(f"{self.condition_name} has dim {cond.shape[-1]}, this model needs {cond_dim}")
        batch_shape = obs.shape[:-1]
        return np.concatenate([obs, np.broadcast_to(cond, (*batch_shape, cond_dim))], -1)

    def _to_tensor(self, x: np.ndarray | torch.Tensor) -> torch.Tensor:
        return torch.as_tensor(x, dtype=torch.float32, device=self.device)

    def as_states(self, x: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Observations (one, or a batch of any shape ending in obs_dim) as a (n, obs_dim) float32 tensor on the
        model's device: what the networks (``policy.encoder``, ``policy.goal_reacher``, ...) take as states."""
        return self._to_tensor(x).reshape(-1, self.obs_dim)

    @torch.no_grad()
    def _minpath_distance(self, goal_reacher: Any, observations: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Eq. (5) in steps from ``goal_reacher``; a single goal is broadcast to every observation."""
        obs = self.as_states(observations)
        return goal_reacher.distance(obs, self.as_states(goals).expand_as(obs)).cpu().numpy()

    # --- persistence -----------------------------------------------------------------------

    def save(self, path: str | pathlib.Path | Any, exclude: Any = None, include: Any = None) -> None:
        """SB3 ``save``, written to a temporary file and renamed, so a checkpoint is never half-written.

        The dataset itself is not saved, only the folder it was loaded from or saved to (an
        in-memory dataset that was never saved has none: pass ``dataset=`` to :meth:`load`).
        """
        if not isinstance(path, str | pathlib.Path):
            return super().save(path, exclude, include)
        final = pathlib.Path(path)
        final = final if final.suffix else final.with_suffix(".zip")
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f".{final.stem}.tmp-{os.getpid()}.zip")
        try:
            super().save(tmp, exclude, include)
            os.replace(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)

    @classmethod
    def load(cls: type[SelfConditionedTD3], path: str | pathlib.Path | io.BufferedIOBase, env: GymEnv | None = None,
             device: torch.device | str = "auto", custom_objects: dict[str, Any] | None = None,
             print_system_info: bool = False, force_reset: bool = True, *, dataset: OfflineDataset | None = None,
             **kwargs: Any) -> SelfConditionedTD3:
        """SB3 ``load``. With ``dataset=`` the model's replay buffer views it; without, no buffer is
        built and the dataset is read from its saved folder only when used (:attr:`dataset`, or an
        offline :meth:`learn`, which then builds the buffer)."""
        if dataset is not None:
            kwargs["_dataset"] = dataset  # SB3 puts kwargs in the model's __dict__: the property's storage
        return super().load(path, env=env, device=device, custom_objects=custom_objects,
                            print_system_info=print_system_info, force_reset=force_reset, **kwargs)



class TaskConditionedTD3(ConditionedTD3):
    """A :class:`ConditionedTD3` whose condition is a task vector w on the sqrt(d) sphere: the zero-shot
    surface of :class:`~sb3_sc.sctd3.SCTD3` and :class:`~sb3_sc.fb.FBTD3`. Subclasses define :meth:`infer_task`."""

    _task: torch.Tensor | None = None

    @property
    def task_dim(self) -> int:
        return self._condition_dim()

    def infer_task(self, next_observations: np.ndarray, rewards: np.ndarray, normalize: bool = True) -> np.ndarray:
        """The task vector (d,) of the reward whose samples are ``rewards[i]`` = r(``next_observations[i]``)."""
        raise NotImplementedError

    def set_task(self, task: np.ndarray | torch.Tensor) -> None:
        """Fix the task used by :meth:`predict` and the other methods when no ``task=`` is given."""
        w = self._to_tensor(task)
        if w.shape != (self.task_dim,):
            raise ValueError(f"task must have shape ({self.task_dim},), got {tuple(w.shape)}")
        self._task = w

    @property
    def task(self) -> np.ndarray | None:
        return None if self._task is None else self._task.cpu().numpy()

    def predict(self, observation: np.ndarray | dict, state: Any = None, episode_start: Any = None,
                deterministic: bool = False, task: np.ndarray | None = None) -> tuple[np.ndarray, Any]:
        """Action of pi(s; w) for ``task`` (or the task of :meth:`set_task`); ``observation`` may
        already end in w (as :class:`~sb3_sc.wrappers.TaskConditionedObservation` gives it)."""
        cond = task if task is not None else self._task
        return super().predict(self._conditioned(cast(np.ndarray, observation), cond), state, episode_start,
                               deterministic)

    def _task_tensor(self, n: int, task: np.ndarray | None) -> torch.Tensor:
        """(n, d): ``task`` (or the task of :meth:`set_task`) repeated for ``n`` states, or one task per state."""
        w = self._to_tensor(task) if task is not None else self._task
        if w is None:
            raise ValueError("no task: pass task= or call set_task() first")
        if w.shape[-1] != self.task_dim:
            raise ValueError(f"task has dim {w.shape[-1]}, this model needs {self.task_dim}")
        if w.dim() > 1 and w.reshape(-1, self.task_dim).shape[0] not in (1, n):
            raise ValueError(f"task has shape {tuple(w.shape)}: expected one task, or one per observation ({n})")
        return w.reshape(-1, self.task_dim).expand(n, self.task_dim)
