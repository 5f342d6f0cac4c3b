"""SC on a reward that charges the actions: r(s, a, s') ~ phi(s') . w + c ||a||^2 (a control cost)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from sb3_sc.common.datasets import reward_sample_indices
from sb3_sc.common.tasks import normalize_task
from sb3_sc.sctd3.sctd3 import SCTD3

SCALES = np.linspace(0.0, 1.0, 11)  # pi(s; w) scaled by each: the candidates between standing still and pi


class CostAwareSC:
    """An SCTD3 model acting on a reward with a control cost, r ~ phi(s') . w + c ||a||^2 (Reacher's,
    MountainCarContinuous', most MuJoCo tasks'), evaluated by SB3's ``evaluate_policy`` on the plain env.

    SC's reward features are of next states (Eq. 10), so w cannot see what an action costs: pi(s; w) pays it in
    full, often with saturated actions, and may do worse than random actions. This agent
    fits c beside the features by least squares on reward samples with their actions, w by Eq. (10) on what the
    cost leaves (r - c ||a||^2), and at each step takes, among pi(s; w) scaled by 0, 0.1, ..., 1 and ``n_uniform``
    uniform actions, the one that maximises c ||a||^2 + psi(s, a; w) . w: the cost paid now on top of the USFA's
    value. Where psi values motion less than it costs, it stands still (Reacher: ``results/action_cost/``). Use it
    where the reward charges the actions; on one that does not, c is about 0 and the choice among candidates only
    adds psi's errors to pi(s; w).

    :param model: a trained SCTD3 (SC or SF features)
    :param n_uniform: uniform candidate actions per step, beside the scaled pi(s; w)
    :param seed: the generator of the uniform candidates
    """

    def __init__(self, model: SCTD3, n_uniform: int = 64, seed: int | None = None) -> None:
        if n_uniform < 0:
            raise ValueError(f"n_uniform must be >= 0, got {n_uniform}")
        self.model, self.n_uniform = model, n_uniform
        self.rng = np.random.default_rng(seed)
        self.low, self.high = model.action_space.low, model.action_space.high
        self.task: np.ndarray | None = None
        self.w: np.ndarray | None = None
        self.cost = 0.0

    @classmethod
    def from_dataset(cls, model: SCTD3, n_reward_samples: int = 10_000, seed: int = 0, **kwargs: Any) -> CostAwareSC:
        """The agent on the reward the model's dataset recorded: :meth:`set_reward` on the transitions that
        :func:`~sb3_sc.common.datasets.reward_samples` draws for ``seed`` (those the plain policy infers w from)."""
        data = model.dataset
        if data is None:
            raise ValueError("the model has no dataset: pass dataset= to SCTD3 or to load, or call set_reward")
        idx = reward_sample_indices(len(data), n_reward_samples, seed)
        agent = cls(model, seed=seed, **kwargs)
        agent.set_reward(data.next_observations[idx], data.rewards[idx], data.actions[idx])
        return agent

    def set_reward(self, next_observations: np.ndarray, rewards: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Fit c and w to reward samples (r_i of a_i, s'_i), as the class docstring says.

        :return: the task w (on the sphere, as :meth:`SCTD3.infer_task` returns it)
        """
        r = np.asarray(rewards, np.float64).reshape(-1)
        a, action_dim = np.asarray(actions, np.float64), self.low.shape[0]
        if a.ndim == 1 and action_dim == 1:
            a = a[:, None]
        if a.shape != (len(r), action_dim):
            raise ValueError(f"actions have shape {a.shape}: expected one action of dim {action_dim} per reward "
                             f"({len(r)})")
        phi = self.model.features(next_observations).astype(np.float64)
        if len(phi) != len(r):
            raise ValueError(f"{len(phi)} next observations but {len(r)} rewards")
        squared = (a ** 2).sum(1)
        self.cost = float(np.linalg.lstsq(np.concatenate([phi, squared[:, None]], 1), r, rcond=None)[0][-1])
        self.w = self.model.infer_task(next_observations, r - self.cost * squared, normalize=False).astype(np.float64)
        self.task = normalize_task(torch.as_tensor(self.w, dtype=torch.float32),
                                   center=self.model.policy.clustered).numpy()
        return self.task

    def values(self, observation: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """c ||a||^2 + psi(s, a; w) . w (in the reward's units) of each of ``actions`` (k, action_dim) at one
        observation, or of (n, k, action_dim) candidates at each of n observations: (k,) or (n, k)."""
        if self.task is None or self.w is None:
            raise ValueError("no task: call set_reward(next_observations, rewards, actions) first")
        candidates = np.asarray(actions, np.float32)
        per_obs = candidates.reshape(-1, candidates.shape[-2], candidates.shape[-1])
        states = np.repeat(np.asarray(observation, np.float32).reshape(len(per_obs), -1), per_obs.shape[1], 0)
        psi = self.model.successor_clusters(states, task=self.task, actions=per_obs.reshape(-1, per_obs.shape[-1]))
        value = psi.astype(np.float64) @ self.w + self.cost * (per_obs.astype(np.float64) ** 2).sum(-1).reshape(-1)
        return value.reshape(candidates.shape[:-1])

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """Actions for a batch of observations (or one), SB3-style: per observation the best candidate."""
        if self.task is None:
            raise ValueError("no task: call set_reward(next_observations, rewards, actions) first")
        obs = np.asarray(observation, np.float32)
        batch = obs.reshape(-1, self.model.obs_dim)
        pi = self.model.predict(batch, deterministic=True, task=self.task)[0]
        uniform = self.rng.uniform(self.low, self.high, (len(batch), self.n_uniform, len(self.low)))
        candidates = np.concatenate([SCALES[None, :, None] * pi[:, None], uniform], 1).astype(np.float32)
        actions = candidates[np.arange(len(batch)), np.argmax(self.values(batch, candidates), 1)]
        return (actions[0] if obs.ndim == 1 else actions), None
