"""Reward-free offline datasets in the ExORL layout (Yarats et al., 2022).

An :class:`OfflineDataset` keeps episodes as ExORL stores them: per episode ``T + 1`` rows, row 0
the reset (action 0, reward 0, discount 1) and row ``i >= 1`` the result of applying
``action[i]``. Transition ``i`` of an episode is ``(observation[i-1], action[i], observation[i])``
with the post-step physics state ``physics[i]``, from which any task's reward is relabelled.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import zipfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol, SupportsFloat, TypedDict, cast, runtime_checkable

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

import sc_envs
from sb3_sc.common.buffers import OfflineReplayBuffer
from sb3_sc.common.io import atomic_directory, write_json
from sb3_sc.common.options import Moved, upgrade

META_FILE = "meta.json"
REQUIRED_KEYS = ("observation", "action", "discount", "physics")
Policy = Callable[[np.ndarray], np.ndarray]
RewardFn = Callable[[np.ndarray], np.ndarray]
COLLECT_CHANGES = {"n_steps": Moved("n_transitions")}  # collect's renamed arguments
GoalRewardFn = Callable[[np.ndarray, np.ndarray, Any], Any]  # a goal env's compute_reward(achieved, desired, info)
NO_PHYSICS = np.zeros(0)  # the physics row of an env that reports none (a foreign env)


@runtime_checkable
class CollectionPolicy(Protocol):
    """What :meth:`OfflineDataset.collect` drives: an action per observation, told each transition it made.

    A learning collector (``sb3_sc.exploration.RNDExplorer``) trains in ``observe``; the fixed ones ignore it.
    """

    def reset(self) -> None: ...

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...

    def observe(self, obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray, terminated: bool,
                truncated: bool) -> None: ...


class ExorlEpisode(TypedDict):
    """One episode as ExORL arrays (see :meth:`OfflineDataset.episode`)."""

    observation: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    discount: np.ndarray
    physics: np.ndarray


class DatasetError(ValueError):
    """A dataset file or array is malformed; the message names the file and the problem."""


def _io_threads() -> int:
    return min(8, os.cpu_count() or 1)


@dataclass(frozen=True)
class _EpisodeFile:
    path: Path
    index: int
    length: int

    @classmethod
    def parse(cls, path: Path) -> _EpisodeFile:
        fields = path.stem.split("_")
        try:
            index, length = int(fields[1]), int(fields[2])
        except (IndexError, ValueError):
            raise DatasetError(f"{path}: name does not follow <prefix>_<index>_<length>.npz") from None
        if length < 1:
            raise DatasetError(f"{path}: empty episode (length {length} in the file name)")
        return cls(path, index, length)

    def order(self) -> tuple[str, int]:
        """Sort key: the writer's prefix (timestamp), then the episode index."""
        return self.path.stem.split("_")[0], self.index


class OfflineDataset:
    """Episodes of ``(s, a, s')`` transitions with their physics states, in ExORL row layout.

    :param observation_rows: (R, obs_dim) float32, all episodes' rows concatenated
    :param action_rows: (R, action_dim) float32; row 0 of each episode is zeros
    :param discount_rows: (R,) float32; 0 marks a terminal next state
    :param physics_rows: (R, state_dim) float64, the state after each row's step
    :param episode_lengths: (E,) number of transitions of each episode (rows = length + 1)
    :param domain: the ``sc_envs`` domain (needed by :meth:`relabel`); None if unknown
    :param reward_rows: (R,) float32 collection-time rewards (never used for training)
    """

    def __init__(
        self,
        observation_rows: np.ndarray,
        action_rows: np.ndarray,
        discount_rows: np.ndarray,
        physics_rows: np.ndarray,
        episode_lengths: np.ndarray,
        domain: str | None = None,
        reward_rows: np.ndarray | None = None,
    ) -> None:
        self.observation_rows = np.asarray(observation_rows, dtype=np.float32)
        self.action_rows = np.asarray(action_rows, dtype=np.float32)
        self.discount_rows = np.asarray(discount_rows, dtype=np.float32).reshape(-1)
        self.physics_rows = np.asarray(physics_rows, dtype=np.float64)
        self.episode_lengths = np.asarray(episode_lengths, dtype=np.int64)
        n_rows = len(self.observation_rows)
        self.reward_rows = (
            np.zeros(n_rows, np.float32) if reward_rows is None else np.asarray(reward_rows, np.float32).reshape(-1)
        )
        self.domain = None if domain is None else sc_envs.domain_of(domain)
        self.path: Path | None = None  # the folder it was loaded from or saved to
        # the Gymnasium id it was collected on (meta.json's env_id); None if unknown
        self.env_id: str | None = None if self.domain is None else sc_envs.env_id(self.domain)
        self._validate()

    # --- structure ---------------------------------------------------------------------------

    def _validate(self) -> None:
        n_rows = len(self.observation_rows)
        if len(self.episode_lengths) == 0 or np.any(self.episode_lengths < 1):
            raise DatasetError("a dataset needs at least one episode, each of length >= 1")
        expected = int(np.sum(self.episode_lengths + 1))
        for name in ("observation_rows", "action_rows", "discount_rows", "physics_rows", "reward_rows"):
            arr = getattr(self, name)
            if len(arr) != expected:
                raise DatasetError(f"{name} has {len(arr)} rows, the episode lengths imply {expected}")
            if not np.all(np.isfinite(arr)):
                raise DatasetError(f"{name} holds NaN or inf")
        for name in ("observation_rows", "action_rows", "physics_rows"):
            if getattr(self, name).ndim != 2:
                raise DatasetError(f"{name} must be 2-D, got shape {getattr(self, name).shape}")
        if self.domain is not None:
            spec = sc_envs.DOMAINS[self.domain]
            for name, dim in (("observation_rows", spec.obs_dim), ("action_rows", spec.action_dim),
                              ("physics_rows", spec.state_dim)):
                if getattr(self, name).shape[1] != dim:
                    raise DatasetError(f"{name} has dim {getattr(self, name).shape[1]}, {self.domain} needs {dim}")
        assert n_rows == expected

    @cached_property
    def row_starts(self) -> np.ndarray:
        """(E,) row index of each episode's reset row."""
        return np.concatenate([[0], np.cumsum(self.episode_lengths + 1)[:-1]]).astype(np.int64)

    @cached_property
    def next_rows(self) -> np.ndarray:
        """(N,) row index of each transition's next state (every row but the reset rows)."""
        mask = np.ones(len(self.observation_rows), dtype=bool)
        mask[self.row_starts] = False
        return np.flatnonzero(mask)

    @cached_property
    def episode_starts(self) -> np.ndarray:
        """(E,) transition index of each episode's first transition."""
        return np.concatenate([[0], np.cumsum(self.episode_lengths)[:-1]]).astype(np.int64)

    @cached_property
    def episode_ids(self) -> np.ndarray:
        """(N,) episode of each transition."""
        return np.repeat(np.arange(len(self.episode_lengths)), self.episode_lengths)

    def __len__(self) -> int:
        return int(self.episode_lengths.sum())

    @property
    def n_episodes(self) -> int:
        return len(self.episode_lengths)

    @cached_property
    def observations(self) -> np.ndarray:
        """(N, obs_dim) float32 state s of each transition."""
        return self.observation_rows[self.next_rows - 1]

    @cached_property
    def next_observations(self) -> np.ndarray:
        """(N, obs_dim) float32 next state s'."""
        return self.observation_rows[self.next_rows]

    @cached_property
    def actions(self) -> np.ndarray:
        """(N, action_dim) float32 agent actions in [-1, 1]."""
        return self.action_rows[self.next_rows]

    @cached_property
    def physics(self) -> np.ndarray:
        """(N, state_dim) float64 physics state after each transition (that of s')."""
        return self.physics_rows[self.next_rows]

    @cached_property
    def rewards(self) -> np.ndarray:
        """(N,) float32 reward the env returned for each transition when the data was collected: its own
        reward, for zero-shot inference of that reward (training never reads it)."""
        return self.reward_rows[self.next_rows]

    @cached_property
    def discounts(self) -> np.ndarray:
        """(N,) float32: 0 where s' is terminal, 1 otherwise."""
        return self.discount_rows[self.next_rows]

    @cached_property
    def timeouts(self) -> np.ndarray:
        """(N,) bool: last transition of an episode that ended without a terminal state."""
        last = np.zeros(len(self), dtype=bool)
        last[self.episode_starts + self.episode_lengths - 1] = True
        return last & (self.discounts > 0)

    def __repr__(self) -> str:
        return (f"OfflineDataset(domain={self.domain!r}, transitions={len(self)}, episodes={self.n_episodes}, "
                f"obs_dim={self.observation_rows.shape[1]}, action_dim={self.action_rows.shape[1]})")

    # --- rewards -----------------------------------------------------------------------------

    def reward_samples(self, task: str | RewardFn | None, n_reward_samples: int = 10_000,
                       seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``n_reward_samples`` random transitions (without replacement): their next observations and ``task``'s
        relabelled rewards, the reward samples of Eq. (10) that ``model.infer_task`` takes."""
        idx = reward_sample_indices(len(self), n_reward_samples, seed)
        return self.next_observations[idx], self.relabel(task)[idx]

    def relabel(self, task: str | RewardFn | None) -> np.ndarray:
        """Reward of every transition for ``task``: a task name of the dataset's domain, relabelled from
        the stored post-step physics (ExORL relabelling), a reward function of the next observations
        (N, obs_dim) -> (N,) (for data of an env that is not ours, which stores no physics), or None:
        the env's own reward, as it was recorded at collection (:attr:`rewards`).

        :return: (N,) float32
        """
        if task is None:
            return self.rewards
        if callable(task):
            rewards = np.asarray(task(self.next_observations), np.float32)
            if rewards.shape != (len(self),):
                raise ValueError(f"the reward function returned shape {rewards.shape}, expected ({len(self)},): "
                                 "one reward per next observation")
            bad = np.flatnonzero(~np.isfinite(rewards))
            if bad.size:
                raise ValueError(f"the reward function returned {bad.size} non-finite rewards (nan or inf), the first "
                                 f"at transition {bad[0]}: {rewards[bad[0]]}")
            return rewards
        if self.domain is None:
            raise ValueError("This dataset has no domain: load it with from_exorl(dir, domain) to relabel it by "
                             "task name, or pass a reward function of the next observations")
        return sc_envs.reward_fn(self.domain, task)(self.physics_rows)[self.next_rows]

    def goal_reward_samples(self, compute_reward: GoalRewardFn, desired_goal: np.ndarray,
                            n_reward_samples: int = 10_000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The reward samples of a goal env's goal: ``n_reward_samples`` random transitions (those of
        :meth:`reward_samples`), rewarded by the env's ``compute_reward(achieved_goal, desired_goal, info)``
        on the achieved goals that a dataset collected through
        :class:`~sb3_sc.common.envs.GoalObservation` stores as its physics."""
        goal = np.asarray(desired_goal, np.float64).reshape(-1)
        if self.physics_rows.shape[1] != len(goal):
            raise ValueError(f"the dataset's physics rows have dim {self.physics_rows.shape[1]}, the desired goal "
                             f"{len(goal)}: relabel a goal env's goals on data collected through "
                             "GoalObservation (sb3_sc.make_env), which stores the achieved goals")
        idx = reward_sample_indices(len(self), n_reward_samples, seed)
        achieved = self.physics[idx]
        rewards = np.asarray(compute_reward(achieved, np.broadcast_to(goal, achieved.shape), {}), np.float32)
        if rewards.shape != (len(idx),):
            raise ValueError(f"compute_reward returned shape {rewards.shape} for {len(idx)} achieved goals, "
                             f"expected ({len(idx)},)")
        return self.next_observations[idx], rewards

    # --- collection --------------------------------------------------------------------------

    @classmethod
    def collect(
        cls,
        env: gym.Env,
        n_transitions: int | None = None,
        policy: str | Policy | CollectionPolicy = "random",
        seed: int = 0,
        reset: str | None = None,
        progress_bar: bool = True,
        **deprecated: Any,
    ) -> OfflineDataset:
        """Roll out ``policy`` in ``env`` for ``n_transitions`` transitions (the last episode may be cut short).

        :param env: an env with a Box observation space. Where its ``info`` holds ``"physics"`` (every
            ``SC/*`` env does), the dataset is relabelled by task name; other envs store physics rows of
            dim 0, and their data is relabelled with a reward function of observations (:meth:`relabel`).
            A Dict env is flattened first by :class:`~sb3_sc.common.envs.GoalObservation` (as
            :func:`~sb3_sc.common.envs.make_env` does), whose physics are a goal env's achieved goals
        :param policy: ``"random"`` (uniform actions), ``"ou"`` (temporally correlated
            Ornstein-Uhlenbeck noise, theta 0.15, sigma 0.3, clipped to [-1, 1]), ``"rnd"`` (URLB's RND
            exploration agent, learning while it collects: ``sb3_sc.exploration.RNDExplorer`` at its CPU
            sizes), a :class:`CollectionPolicy` (e.g. an ``RNDExplorer`` of other sizes) or a callable obs -> action
        :param seed: seeds the env's first reset and the policy noise (and the RND agent's networks)
        :param reset: start mode passed as ``reset(options={"reset": ...})``; mazes default to
            ``"uniform"`` (starts anywhere in the free space: from the URLB start random play never
            leaves the first room) and, for ``"rnd"``, to ``"urlb"`` (ExORL's maze data came from RND
            from the standard start); other envs use their own reset
        :param deprecated: ``n_steps``, the old name of ``n_transitions``
        """
        n_transitions = upgrade("OfflineDataset.collect", deprecated, COLLECT_CHANGES,
                                {"n_transitions": n_transitions}, stacklevel=3)["n_transitions"]
        if n_transitions is None:
            raise TypeError("OfflineDataset.collect() missing the argument 'n_transitions'")
        if n_transitions < 1:
            raise ValueError(f"n_transitions must be >= 1, got {n_transitions}")
        if not isinstance(env.observation_space, gym.spaces.Box) or len(env.observation_space.shape) != 1:
            raise ValueError(f"collect needs a flat Box observation space, got {env.observation_space}; wrap a "
                             "Dict env in GoalObservation (sb3_sc.make_env does), which also stores a goal env's "
                             "achieved goals")
        if not isinstance(env.action_space, gym.spaces.Box):
            raise ValueError(f"collect needs a Box action space (continuous actions), got {env.action_space}: "
                             "sb3-sc's agents are TD3s")
        domain = getattr(env.unwrapped, "domain", None)
        if reset is None and domain is not None and sc_envs.geometry(domain) is not None:
            reset = "urlb" if policy == "rnd" else "uniform"
        options = None if reset is None else {"reset": reset}
        act = _make_policy(policy, env, n_transitions, seed)
        act_dim = int(np.prod(cast(gym.spaces.Box, env.action_space).shape))

        rows: dict[str, list[np.ndarray]] = {k: [] for k in ("observation", "action", "reward", "discount", "physics")}
        lengths: list[int] = []
        collected = 0
        with tqdm(total=n_transitions, desc="collect", disable=not progress_bar, unit="step") as bar:
            while collected < n_transitions:
                obs, info = env.reset(seed=seed if not lengths else None, options=options)
                ep: dict[str, list] = {k: [] for k in rows}
                _append_row(ep, obs, np.zeros(act_dim, np.float32), 0.0, 1.0, info.get("physics", NO_PHYSICS))
                act.reset()
                done = False
                while not done and collected < n_transitions:
                    action = np.asarray(act(obs), dtype=np.float32).reshape(env.action_space.shape)
                    next_obs, reward, terminated, truncated, info = env.step(action)
                    act.observe(obs, action, next_obs, terminated, truncated)
                    obs = next_obs
                    _append_row(ep, obs, action, reward, 0.0 if terminated else 1.0, info.get("physics", NO_PHYSICS))
                    done = terminated or truncated
                    collected += 1
                    bar.update(1)
                for k in rows:
                    rows[k].append(np.stack(ep[k]))
                lengths.append(len(ep["action"]) - 1)
        data = cls(
            observation_rows=np.concatenate(rows["observation"]),
            action_rows=np.concatenate(rows["action"]),
            discount_rows=np.concatenate(rows["discount"]),
            physics_rows=np.concatenate(rows["physics"]),
            episode_lengths=np.array(lengths),
            domain=domain,
            reward_rows=np.concatenate(rows["reward"]),
        )
        if env.spec is not None:
            data.env_id = env.spec.id
        return data

    # --- ExORL files -------------------------------------------------------------------------

    def episode(self, i: int) -> ExorlEpisode:
        """Episode ``i`` as ExORL arrays (``T + 1`` rows; reward and discount of shape (T + 1, 1))."""
        sl = slice(self.row_starts[i], self.row_starts[i] + self.episode_lengths[i] + 1)
        return {
            "observation": self.observation_rows[sl],
            "action": self.action_rows[sl],
            "reward": self.reward_rows[sl, None],
            "discount": self.discount_rows[sl, None],
            "physics": self.physics_rows[sl],
        }

    def save(self, path: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write ``<path>/buffer/<timestamp>_<index>_<length>.npz`` per episode and ``meta.json``, atomically.

        ExORL tools read the buffer folder as their own; ``meta.json`` records the domain.
        """
        stamp = datetime.datetime.now().strftime("%Y%m%dT%H%M%S")
        with atomic_directory(path, overwrite=overwrite) as tmp:
            buffer = tmp / "buffer"
            buffer.mkdir()

            def write(i: int) -> None:
                np.savez_compressed(buffer / f"{stamp}_{i}_{self.episode_lengths[i]}.npz", **self.episode(i))

            with ThreadPoolExecutor(_io_threads()) as pool:
                list(pool.map(write, range(self.n_episodes)))
            write_json(tmp / META_FILE, {"format": "exorl", "domain": self.domain, "env_id": self.env_id,
                                         "transitions": len(self), "episodes": self.n_episodes})
        self.path = Path(path).resolve()
        return Path(path)

    @classmethod
    def load(cls, path: str | os.PathLike, domain: str | None = None, progress_bar: bool = False) -> OfflineDataset:
        """Load an ExORL-layout folder (``<path>/buffer/*.npz``, or the buffer folder itself).

        :param domain: the ``sc_envs`` domain; read from ``meta.json`` when the folder has one
        :raises DatasetError: naming the file, on a missing key, wrong shape or dtype, NaN/inf, an
            empty or truncated episode, a corrupt npz or dims that do not match the domain
        """
        root = Path(path)
        buffer = root / "buffer" if (root / "buffer").is_dir() else root
        if not buffer.is_dir():
            raise DatasetError(f"{root}: no such dataset folder")
        meta_path = root / META_FILE
        env_id = None
        if meta_path.exists():
            try:
                meta = json.loads(meta_path.read_text())
            except json.JSONDecodeError as e:
                raise DatasetError(f"{meta_path}: not valid JSON ({e})") from None
            if domain is not None and meta.get("domain") not in (None, domain):
                raise DatasetError(f"{meta_path}: dataset domain {meta['domain']!r} does not match {domain!r}")
            domain = domain or meta.get("domain")
            env_id = meta.get("env_id")
        spec = sc_envs.DOMAINS[sc_envs.domain_of(domain)] if domain is not None else None
        files = sorted((_EpisodeFile.parse(p) for p in buffer.glob("*.npz")), key=_EpisodeFile.order)
        if not files:
            raise DatasetError(f"{buffer}: no episode files (*.npz)")
        first = _read_episode(files[0], spec, None)
        dims = {k: first[k].shape[1] for k in ("observation", "action", "physics")}
        n_rows = sum(f.length + 1 for f in files)
        out = {
            "observation": np.empty((n_rows, dims["observation"]), np.float32),
            "action": np.empty((n_rows, dims["action"]), np.float32),
            "physics": np.empty((n_rows, dims["physics"]), np.float64),
            "discount": np.empty(n_rows, np.float32),
            "reward": np.empty(n_rows, np.float32),
        }
        starts = np.concatenate([[0], np.cumsum([f.length + 1 for f in files])[:-1]])

        def fill(i: int) -> None:
            arrays = first if i == 0 else _read_episode(files[i], spec, dims)
            sl = slice(starts[i], starts[i] + files[i].length + 1)
            for k, v in arrays.items():
                out[k][sl] = v.reshape(out[k][sl].shape)

        with ThreadPoolExecutor(_io_threads()) as pool:
            list(tqdm(pool.map(fill, range(len(files))), total=len(files), desc="load", disable=not progress_bar))
        data = cls(out["observation"], out["action"], out["discount"], out["physics"],
                   np.array([f.length for f in files]), domain=domain, reward_rows=out["reward"])
        data.path = root.resolve()
        if env_id is not None:
            data.env_id = env_id
        return data

    @classmethod
    def from_exorl(cls, path: str | os.PathLike, domain: str, progress_bar: bool = True) -> OfflineDataset:
        """Load a real ExORL download (``datasets/<domain>/<algo>``) by the same code path as :meth:`load`."""
        return cls.load(path, domain=domain, progress_bar=progress_bar)

    # --- Minari ------------------------------------------------------------------------------

    def to_minari(self, dataset_id: str, algorithm_name: str = "sb3_sc.collect", **kwargs: Any) -> Any:
        """Export as a Minari dataset; physics states travel in ``infos["physics"]``.

        :param dataset_id: Minari id, e.g. ``"sb3_sc/point_mass_maze/random-v0"``
        """
        import minari
        from minari.data_collector import EpisodeBuffer

        if self.domain is None:
            raise ValueError("to_minari needs a dataset with a domain")
        buffers = []
        for i in range(self.n_episodes):
            ep = self.episode(i)
            terminal = ep["discount"][1:, 0] == 0
            buffers.append(EpisodeBuffer(
                id=i,
                observations=ep["observation"],
                actions=ep["action"][1:],
                rewards=ep["reward"][1:, 0].astype(np.float64),
                terminations=terminal,
                truncations=~terminal & (np.arange(len(terminal)) == len(terminal) - 1),
                infos={"physics": ep["physics"]},
            ))
        env = gym.make(sc_envs.env_id(self.domain))
        try:
            return minari.create_dataset_from_buffers(dataset_id, buffers, env=env, algorithm_name=algorithm_name,
                                                      **kwargs)
        finally:
            env.close()

    @classmethod
    def from_minari(cls, dataset_id: str) -> OfflineDataset:
        """Load a local Minari dataset (exported by :meth:`to_minari`, or any with ``infos["physics"]``)."""
        import minari

        data = minari.load_dataset(dataset_id)
        env_id = data.spec.env_spec.id if data.spec.env_spec is not None else None
        domain = sc_envs.domain_of(env_id) if env_id in sc_envs.env_ids() else None
        rows: dict[str, list[np.ndarray]] = {k: [] for k in ("observation", "action", "reward", "discount", "physics")}
        lengths = []
        for ep in data.iterate_episodes():
            if "physics" not in ep.infos:
                raise DatasetError(f"Minari dataset {dataset_id}: episode {ep.id} has no infos['physics']")
            t = len(ep.actions)
            rows["observation"].append(np.asarray(ep.observations))
            rows["action"].append(np.concatenate([np.zeros((1, ep.actions.shape[1])), ep.actions]))
            rows["reward"].append(np.concatenate([[0.0], ep.rewards]))
            rows["discount"].append(np.concatenate([[1.0], 1.0 - np.asarray(ep.terminations, np.float64)]))
            rows["physics"].append(np.asarray(ep.infos["physics"]))
            lengths.append(t)
        cat = {k: np.concatenate(v) for k, v in rows.items()}
        data = cls(cat["observation"], cat["action"], cat["discount"], cat["physics"], np.array(lengths),
                   domain=domain, reward_rows=cat["reward"])
        data.env_id = env_id
        return data

    # --- Stable-Baselines3 -------------------------------------------------------------------

    def to_replay_buffer(
        self,
        observation_space: gym.spaces.Box | None = None,
        action_space: gym.spaces.Box | None = None,
        rewards: np.ndarray | None = None,
        device: str = "cpu",
    ) -> OfflineReplayBuffer:
        """The dataset as an SB3 ``ReplayBuffer`` that views its rows (no copy, no per-transition ``add``).

        Actions are scaled from ``action_space`` to [-1, 1] as SB3 stores them; the end of an
        episode without a terminal state is a timeout (done, and not terminal in ``sample()``).

        :param rewards: (N,) rewards to store, e.g. ``relabel(task)``; zeros without
        """
        return OfflineReplayBuffer(self, observation_space, action_space, rewards=rewards, device=device)

    # --- inspection --------------------------------------------------------------------------

    def digest(self) -> str:
        """Hash of what training reads (observations, actions, discounts, episode lengths): two datasets
        with the same digest are the same data, whichever run or machine collected them."""
        h = hashlib.sha256()
        for array in (self.observation_rows, self.action_rows, self.discount_rows, self.episode_lengths):
            h.update(str(array.shape).encode())
            h.update(np.ascontiguousarray(array).tobytes())
        return h.hexdigest()[:12]

    def summary(self) -> dict[str, Any]:
        """Size, episodes, observation/action ranges and, for mazes, the visited fraction of the free area."""
        out: dict[str, Any] = {
            "domain": self.domain,
            "transitions": len(self),
            "episodes": self.n_episodes,
            "episode_length": {"min": int(self.episode_lengths.min()), "max": int(self.episode_lengths.max())},
            "observation_min": self.observation_rows.min(0).round(4).tolist(),
            "observation_max": self.observation_rows.max(0).round(4).tolist(),
            "action_min": self.action_rows.min(0).round(4).tolist(),
            "action_max": self.action_rows.max(0).round(4).tolist(),
            "terminals": int((self.discounts == 0).sum()),
            "digest": self.digest(),
        }
        geometry = sc_envs.geometry(self.domain) if self.domain else None
        if geometry is not None:
            out["visited_free_fraction"] = round(geometry.coverage(self.physics_rows[:, :2])[0], 4)
        return out


def _append_row(ep: dict[str, list], obs: np.ndarray, action: np.ndarray, reward: SupportsFloat, discount: float,
                physics: np.ndarray) -> None:
    ep["observation"].append(np.asarray(obs, np.float32))
    ep["action"].append(np.asarray(action, np.float32))
    ep["reward"].append(np.float32(reward))
    ep["discount"].append(np.float32(discount))
    ep["physics"].append(np.asarray(physics, np.float64))


class _FixedPolicy:
    """A collection policy that does not learn from what it collects."""

    def reset(self) -> None:
        pass

    def observe(self, obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray, terminated: bool,
                truncated: bool) -> None:
        pass


class _RandomPolicy(_FixedPolicy):
    """Uniform actions over the env's bounds."""

    def __init__(self, space: gym.spaces.Box, rng: np.random.Generator) -> None:
        self.space, self.act_dim, self.rng = space, int(np.prod(space.shape)), rng
        self.unit = bool(np.all(space.low == -1.0) and np.all(space.high == 1.0))

    def _in_bounds(self, u: np.ndarray) -> np.ndarray:
        """``u`` in [-1, 1] as an action of the env's bounds (``u`` itself on a [-1, 1] Box)."""
        if self.unit:
            return u
        low, high = self.space.low.reshape(-1), self.space.high.reshape(-1)
        return low + (u + 1.0) / 2.0 * (high - low)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self._in_bounds(self.rng.uniform(-1.0, 1.0, self.act_dim))


class _OUPolicy(_RandomPolicy):
    """x <- (1 - theta) x + sigma N(0, I), clipped to [-1, 1] and mapped onto the env's bounds; x = 0 at each
    episode start."""

    theta, sigma = 0.15, 0.3

    def reset(self) -> None:
        self.x = np.zeros(self.act_dim)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.x = (1 - self.theta) * self.x + self.sigma * self.rng.standard_normal(self.act_dim)
        return self._in_bounds(np.clip(self.x, -1.0, 1.0))


class _CallablePolicy(_FixedPolicy):
    def __init__(self, fn: Policy) -> None:
        self.fn = fn

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.fn(obs)


def _make_policy(policy: str | Policy | CollectionPolicy, env: gym.Env, n_transitions: int,
                 seed: int) -> CollectionPolicy:
    """The collection policy named by ``policy`` (or ``policy`` itself), seeded by ``seed``.

    :param n_transitions: the collection size (the RND agent's replay capacity, at most 1M as in URLB)
    """
    if isinstance(policy, CollectionPolicy):
        return policy
    if callable(policy):
        return _CallablePolicy(policy)
    space = cast(gym.spaces.Box, env.action_space)
    if policy in ("random", "ou") and not space.is_bounded():
        raise ValueError(f"policy {policy!r} draws actions within the env's bounds; its action space {space} is "
                         "unbounded: pass a callable policy")
    if policy == "random":
        return _RandomPolicy(space, np.random.default_rng(seed))
    if policy == "ou":
        return _OUPolicy(space, np.random.default_rng(seed))
    if policy in COLLECTORS:
        return COLLECTORS[policy](env, n_transitions, seed)
    raise ValueError(f"Unknown collection policy {policy!r}: expected 'random', 'ou', "
                     f"{''.join(repr(name) + ', ' for name in COLLECTORS)}or a callable")


Collector = Callable[[gym.Env, int, int], CollectionPolicy]
COLLECTORS: dict[str, Collector] = {}
"""Learning collection policies by name, (env, n_transitions, seed) -> the policy: ``"rnd"``, registered by
:mod:`sb3_sc.exploration` (above this layer)."""


def register_collector(name: str, collector: Collector) -> None:
    """Make ``OfflineDataset.collect(..., policy=name)`` collect with ``collector(env, n_transitions, seed)``."""
    COLLECTORS[name] = collector


def _read_episode(f: _EpisodeFile, spec: sc_envs.DomainSpec | None, dims: dict[str, int] | None) -> dict:
    """Read and check one ExORL episode file; any problem raises a DatasetError naming it."""
    try:
        with np.load(f.path, allow_pickle=False) as npz:
            missing = [k for k in REQUIRED_KEYS if k not in npz.files]
            if missing:
                raise DatasetError(f"{f.path}: missing key(s) {', '.join(missing)} (has {', '.join(npz.files)})")
            arrays = {k: npz[k] for k in (*REQUIRED_KEYS, "reward") if k in npz.files}
    except DatasetError:
        raise
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as e:
        raise DatasetError(f"{f.path}: corrupt npz ({type(e).__name__}: {e})") from None
    arrays.setdefault("reward", np.zeros((f.length + 1, 1), np.float32))
    expected_dims = dims or {}
    if spec is not None:
        expected_dims = {"observation": spec.obs_dim, "action": spec.action_dim, "physics": spec.state_dim}
    for k, v in arrays.items():
        if not (np.issubdtype(v.dtype, np.floating) or np.issubdtype(v.dtype, np.integer)):
            raise DatasetError(f"{f.path}: key {k!r} has dtype {v.dtype}, expected a float array")
        if len(v) != f.length + 1:
            raise DatasetError(f"{f.path}: key {k!r} has {len(v)} rows, the file name says {f.length} transitions "
                               f"({f.length + 1} rows with the reset row): truncated episode file")
        if k in ("discount", "reward"):
            if v.ndim not in (1, 2) or v.size != f.length + 1:
                raise DatasetError(f"{f.path}: key {k!r} must have shape ({f.length + 1}, 1), got {v.shape}")
        elif v.ndim != 2:
            raise DatasetError(f"{f.path}: key {k!r} must be 2-D (rows, dim), got shape {v.shape}")
        elif k in expected_dims and v.shape[1] != expected_dims[k]:
            what = f"domain {spec.env_id}" if spec is not None else "the first episode file"
            raise DatasetError(f"{f.path}: key {k!r} has dim {v.shape[1]}, {what} needs {expected_dims[k]}")
        if not np.all(np.isfinite(v)):
            raise DatasetError(f"{f.path}: key {k!r} holds NaN or inf")
    return arrays


def reward_samples(dataset: Any, task: str | RewardFn | None, n_reward_samples: int = 10_000,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n_reward_samples`` random transitions of ``dataset``: their next observations and ``task``'s
    relabelled rewards (the reward samples of Eq. 10; ``task`` may be a reward function of next
    observations, see :meth:`~sb3_sc.common.datasets.OfflineDataset.relabel`)."""
    if dataset is None:
        raise ValueError("zero-shot inference needs the model's dataset (pass dataset= to the model or to load)")
    return dataset.reward_samples(task, n_reward_samples, seed)


def reward_sample_indices(n_transitions: int, n_reward_samples: int = 10_000, seed: int = 0) -> np.ndarray:
    """The transitions that :func:`reward_samples` draws (without replacement), for callers that relabel once."""
    return np.random.default_rng(seed).choice(n_transitions, size=min(n_reward_samples, n_transitions), replace=False)
