"""URLB's RND exploration agent on SB3's TD3: the collection policy behind ``OfflineDataset.collect(policy="rnd")``.

URLB's RND agent is DDPG with twin critics (clipped double Q), target policy smoothing
(std 0.2, clip 0.3), no actor delay, Gaussian exploration noise of std 0.2, uniform random actions
for the first ``num_seed_frames`` steps and one update every 2 steps, trained on the RND intrinsic
reward alone. That is SB3's ``TD3`` with ``policy_delay=1`` and URLB's networks
(:class:`~sb3_sc.exploration.policies.URLBTD3Policy`): this module builds one, feeds its
``ReplayBuffer`` from the collection loop and calls its ``train``; the intrinsic reward comes from
:class:`~sb3_sc.exploration.rnd.RNDReplayBuffer`, which relabels every sampled batch.

Why not ``TD3.learn``: ``OfflineDataset.collect`` owns the rollout (ExORL rows with physics,
resets from the env's standard start, the progress bar); the explorer only answers ``act(obs)``
and ``observe(...)``, so every collection policy goes through the same loop.

Sizes: :data:`URLB_SIZES` are URLB's (hidden 1024 for actor, critics and RND, ``rnd_rep_dim``
512, batch 1024, one update every 2 steps, lr 1e-4, n-step 3, 4000 seed steps). :data:`CPU_SIZES`,
the default, is what fits 1M transitions in about an hour of one CPU thread: hidden 128, rep_dim
128, batch 256 and one update every 4 steps, with lr 1e-3 (n-step, noise and seed steps
unchanged). One update costs at least ~4 ms of SB3 overhead on a CPU however small the networks,
so at one update every 2 steps the hour is out of reach; every 4 steps with batch 256 replays as
many samples per transition (64) as batch 128 every 2. The RND output (512 -> 128) was most of the
RND's cost. With 8x fewer samples per transition than URLB, lr 1e-4 (and 3e-4) left the maze agent
pressed into a corner of the first room after 30k steps (6% of the free area); lr 1e-3 (SB3's TD3
default) left it: 15% (these networks) and 31% (SB3's ReLU MLPs) of the free area after 30k steps
on seed 0, 25% and 21% after 50k on seed 1. With the ReLU MLPs the quadruped agent's actions
saturated at +-1 on every joint and it lay still; URLB's LayerNorm + tanh first layer keeps it
moving. ``benchmarks/studies/dataset_coverage.py`` measures speed and coverage.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.logger import Logger

from sb3_sc.common.threads import torch_threads
from sb3_sc.exploration.policies import URLBTD3Policy
from sb3_sc.exploration.rnd import RND, RNDReplayBuffer


@dataclass(frozen=True)
class RNDSizes:
    """Hyperparameters of the RND agent; the defaults are URLB's (its names in brackets).

    :param hidden_dim: width of the two hidden layers of actor, critics and RND networks [hidden_dim]
    :param rep_dim: RND output size [rnd_rep_dim]
    :param batch_size: transitions per gradient step [batch_size]
    :param learning_rate: Adam step size of actor, critics and predictor [lr]
    :param learning_starts: uniform random actions, and no update, for this many steps [num_seed_frames]
    :param train_freq: one gradient step every ``train_freq`` environment steps [update_every_steps]
    :param exploration_std: std of the Gaussian action noise [stddev_schedule]
    :param target_noise_clip: clip of the target policy smoothing noise (std = exploration_std) [stddev_clip]
    :param n_steps: n-step returns [nstep]
    :param gamma: discount [discount]
    :param tau: target network update rate [critic_target_tau]
    """

    hidden_dim: int = 1024
    rep_dim: int = 512
    batch_size: int = 1024
    learning_rate: float = 1e-4
    learning_starts: int = 4000
    train_freq: int = 2
    exploration_std: float = 0.2
    target_noise_clip: float = 0.3
    n_steps: int = 3
    gamma: float = 0.99
    tau: float = 0.01


URLB_SIZES = RNDSizes()
CPU_SIZES = replace(URLB_SIZES, hidden_dim=128, rep_dim=128, batch_size=256, train_freq=4, learning_rate=1e-3)


class RNDExplorer:
    """An RND-driven TD3 agent that learns while it collects: ``act(obs)``, then ``observe(...)`` each step.

    :param env: gives the observation and action spaces (a flat Box and a Box in [-1, 1]); never stepped here
    :param sizes: :data:`CPU_SIZES` by default, :data:`URLB_SIZES` for URLB's
    :param buffer_size: replay capacity (URLB: 1M); the collection size is enough
    :param seed: seeds TD3 (torch and SB3's sampling) and the exploration noise
    :param device: torch device
    :param threads: torch's CPU threads while it acts and trains (restored in between). One by default: the
        networks' rounding, and so the whole dataset, would otherwise change with the machine's thread count
        (seed 0's walker data differs at 7k steps between 1 and 2 threads); None leaves torch's setting
    """

    def __init__(self, env: gym.Env, sizes: RNDSizes = CPU_SIZES, buffer_size: int = 1_000_000, seed: int = 0,
                 device: str = "cpu", threads: int | None = 1) -> None:
        obs_space, act_space = env.observation_space, env.action_space
        if not (isinstance(obs_space, gym.spaces.Box) and isinstance(act_space, gym.spaces.Box)
                and np.all(act_space.low == -1) and np.all(act_space.high == 1)):
            raise ValueError("RNDExplorer needs a Box observation space and a Box action space in [-1, 1]")
        self.sizes = sizes
        self.rng = np.random.default_rng(seed)
        self.act_dim = int(np.prod(act_space.shape))
        with torch.random.fork_rng():  # the RND networks' own seed, leaving the global stream to TD3
            torch.manual_seed(seed)
            rnd = RND(int(np.prod(obs_space.shape)), sizes.hidden_dim, sizes.rep_dim, sizes.learning_rate).to(device)
        self.model = TD3(
            URLBTD3Policy, env, learning_rate=sizes.learning_rate, buffer_size=buffer_size,
            learning_starts=sizes.learning_starts, batch_size=sizes.batch_size, tau=sizes.tau, gamma=sizes.gamma,
            train_freq=sizes.train_freq, gradient_steps=1, policy_delay=1,
            target_policy_noise=sizes.exploration_std, target_noise_clip=sizes.target_noise_clip,
            replay_buffer_class=RNDReplayBuffer,
            replay_buffer_kwargs={"rnd": rnd, "n_steps": sizes.n_steps, "gamma": sizes.gamma},
            policy_kwargs={"net_arch": [sizes.hidden_dim, sizes.hidden_dim], "optimizer_kwargs": {"fused": True}},
            seed=seed, device=device,
        )
        self.model.set_logger(Logger(folder=None, output_formats=[]))
        self.buffer: RNDReplayBuffer = self.model.replay_buffer  # type: ignore[assignment]
        self.rnd = rnd
        self.threads = threads
        self.steps = 0

    def reset(self) -> None:
        """Episode start (the noise is white: nothing to reset)."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Uniform actions during the seed steps, then the actor's action plus clipped Gaussian noise."""
        if self.steps < self.sizes.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.act_dim)
        with torch.no_grad(), torch_threads(self.threads):
            mu = self.model.actor(torch.as_tensor(obs, device=self.model.device).reshape(1, -1))[0].cpu().numpy()
        return np.clip(mu + self.sizes.exploration_std * self.rng.standard_normal(self.act_dim), -1.0, 1.0)

    def observe(self, obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray, terminated: bool,
                truncated: bool) -> None:
        """Store the transition (reward-free) and, every ``train_freq`` steps after the seed steps, train once.

        :param truncated: the episode hit its time limit (stored as a timeout: bootstrapped, as SB3 does)
        """
        self.buffer.add(obs[None], next_obs[None], action[None], np.zeros(1, np.float32),
                        np.array([terminated or truncated]), [{"TimeLimit.truncated": truncated and not terminated}])
        self.steps += 1
        if self.steps >= self.sizes.learning_starts and self.steps % self.sizes.train_freq == 0:
            with torch_threads(self.threads):
                self.model.train(gradient_steps=1, batch_size=self.sizes.batch_size)

    def config(self) -> dict[str, Any]:
        """The sizes as a plain dict (for results files)."""
        return asdict(self.sizes)
