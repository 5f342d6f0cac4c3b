"""An :class:`~sb3_sc.common.datasets.OfflineDataset` as SB3's replay buffer, without a copy of its rows."""

from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


class TransitionRows(Protocol):
    """What the buffer reads of a dataset (:class:`~sb3_sc.common.datasets.OfflineDataset` has it): the ExORL
    rows, the row of each transition's s', and where each episode starts and how long it is."""

    @property
    def observation_rows(self) -> np.ndarray: ...
    @property
    def action_rows(self) -> np.ndarray: ...
    @property
    def discount_rows(self) -> np.ndarray: ...
    @property
    def next_rows(self) -> np.ndarray: ...
    @property
    def episode_starts(self) -> np.ndarray: ...
    @property
    def episode_lengths(self) -> np.ndarray: ...


class OfflineReplayBuffer(ReplayBuffer):
    """An SB3 ``ReplayBuffer`` whose arrays are a dataset's rows in the ExORL episode layout.

    Slot ``k`` is the dataset's row ``k``: ``observations[k]`` is that row's state, and ``actions[k]``,
    ``rewards[k]``, ``dones[k]``, ``timeouts[k]`` and ``discounts[k]`` belong to the step that led to it
    (ExORL stores a step's action, reward and discount with its result). Transition ``i`` ends in row
    ``k = next_rows[i]`` and is ``(observations[k - 1], actions[k], observations[k])``: s and s' are
    found by index in the one ``observations`` array, and there is no ``next_observations`` array. The
    reset row that opens an episode ends no transition and is never sampled.

    ``observations`` and ``discounts`` are views of the dataset's arrays, as is ``actions`` when the
    action space is [-1, 1] (the actions SB3 stores); reward-free rewards are a zero-stride view. The
    copies are ``dones`` and ``timeouts`` (one float32 per row each, as SB3 has them), a rescaled
    ``actions`` for other action bounds and the rows of relabelled ``rewards``. ``dones`` marks each
    episode's last row and the terminal rows, ``timeouts`` the last rows that are not terminal, so
    :meth:`sample` gives ``dones`` = terminal only, as SB3 does with ``handle_timeout_termination``.

    The buffer is read-only: :meth:`add` raises. :class:`~sb3_sc.common.sampler.TransitionSampler`
    draws its tensor batches from the same arrays.

    :param dataset: the transitions
    :param observation_space: the env's (flat Box of the dataset's observation dim; default unbounded)
    :param action_space: the env's: the dataset's actions, in its units, are scaled to [-1, 1] as SB3
        stores them (default: [-1, 1], the actions as they are)
    :param rewards: (N,) reward of each transition, e.g. ``dataset.relabel(task)``; None: zeros
    :param device: where :meth:`sample` puts its tensors
    """

    def __init__(
        self,
        dataset: TransitionRows,
        observation_space: gym.spaces.Box | None = None,
        action_space: gym.spaces.Box | None = None,
        rewards: np.ndarray | None = None,
        device: torch.device | str = "auto",
    ) -> None:
        n_rows, obs_dim = dataset.observation_rows.shape
        act_dim = dataset.action_rows.shape[1]
        if observation_space is None:
            observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        if action_space is None:
            action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)
        # ReplayBuffer.__init__ would allocate empty arrays for every slot: skipped, as SB3's DictReplayBuffer does
        super(ReplayBuffer, self).__init__(n_rows, observation_space, action_space, device, n_envs=1)
        if self.obs_shape != (obs_dim,) or self.action_dim != act_dim:
            raise ValueError(f"spaces with observation shape {self.obs_shape} and action dim {self.action_dim} do "
                             f"not match the dataset's observation dim {obs_dim} and action dim {act_dim}")
        self.optimize_memory_usage = False  # SB3's flag means s' in the next slot; here s is in the previous one
        self.handle_timeout_termination = True
        self.next_rows = dataset.next_rows
        self.episode_starts, self.episode_lengths = dataset.episode_starts, dataset.episode_lengths
        self.observations = dataset.observation_rows[:, None]
        self.actions = _unit_actions(dataset.action_rows, action_space)[:, None]
        self.discounts = dataset.discount_rows
        last = np.zeros(n_rows, dtype=bool)
        last[self.next_rows[self.episode_starts + self.episode_lengths - 1]] = True
        terminal = self.discounts == 0
        self.dones = (last | terminal).astype(np.float32)[:, None]
        self.timeouts = (last & ~terminal).astype(np.float32)[:, None]
        if rewards is None:
            self.rewards = np.broadcast_to(np.float32(0.0), (n_rows, 1))
        else:
            rewards = np.asarray(rewards, np.float32).reshape(-1)
            if len(rewards) != self.size():
                raise ValueError(f"{len(rewards)} rewards for {self.size()} transitions")
            self.rewards = np.zeros((n_rows, 1), np.float32)
            self.rewards[self.next_rows, 0] = rewards
        self.full = True

    def size(self) -> int:
        """The number of transitions (the rows less one reset row per episode)."""
        return len(self.next_rows)

    def add(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError("an OfflineReplayBuffer holds a fixed dataset: it takes no new transitions")

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> ReplayBufferSamples:
        """Uniform transitions, drawn with numpy's global generator as SB3's ``ReplayBuffer.sample``."""
        return self._get_samples(self.next_rows[np.random.randint(0, self.size(), size=batch_size)], env=env)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        """The transitions that end in rows ``batch_inds``."""
        data = (
            self._normalize_obs(self.observations[batch_inds - 1, 0], env),
            self.actions[batch_inds, 0],
            self._normalize_obs(self.observations[batch_inds, 0], env),
            self.dones[batch_inds] * (1 - self.timeouts[batch_inds]),  # terminal only, as SB3 with timeouts
            self._normalize_reward(self.rewards[batch_inds], env),
        )
        return ReplayBufferSamples(*(self.to_torch(np.asarray(x)) for x in data))


def _unit_actions(actions: np.ndarray, action_space: gym.spaces.Box) -> np.ndarray:
    """``actions`` in ``action_space``'s units scaled to [-1, 1], as SB3 stores them; ``actions`` itself
    (no copy, no rounding) when the bounds are already [-1, 1]."""
    low, high = action_space.low, action_space.high
    if np.all(low == -1.0) and np.all(high == 1.0):
        return actions
    return (2.0 * (actions - low) / (high - low) - 1.0).astype(np.float32)
