"""FBTD3: Forward-Backward representations (Touati et al., 2023) with a TD3 actor, acting zero-shot on any reward."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch
from stable_baselines3.common.type_aliases import GymEnv

from sb3_sc.common.conditioned import TaskConditionedTD3
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.networks import ConditionedCritic, optimize, policy_q, smoothed_action, soft_update
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.common.tasks import normalize_task, sample_tasks
from sb3_sc.fb.policies import FBTD3Policy


def _off_diagonal_mean(x: torch.Tensor) -> torch.Tensor:
    """Mean over i != j of the last two (square) dims of ``x``."""
    n = x.shape[-1]
    eye = torch.eye(n, dtype=torch.bool, device=x.device)
    return x.masked_fill(eye, 0).sum((-2, -1)) / (n * (n - 1))


def fb_loss(forward: torch.Tensor, backward: torch.Tensor, target_m: torch.Tensor,
            bootstrap_weights: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The FB loss of Touati et al. (2023) on a batch, as its (off-diagonal, diagonal) parts.

    With M_k = F_k B^T (n x n for a batch of n) for each twin k, row i a transition (s_i, a_i, s'_i, z_i) and column j a
    state s'_j of the data distribution rho:

    - off-diagonal: 0.5 sum_k mean_{i != j} (M_k[i, j] - gamma_i target_M[i, j])^2, the Bellman residual of the
      successor measure's density relative to rho, on pairs of independent samples;
    - diagonal: -sum_k mean_i M_k[i, i], the measure's mass on the transition's own next state (the
      -2 E[F(s, a, z)^T B(s')] term, halved with the squares).

    :param forward: (n_twins, n, d) online F_k(s_i, a_i, z_i)
    :param backward: (n, d) online B(s'_j)
    :param target_m: (n, n) min over twins of Fbar_k(s'_i, pi(s'_i, z_i), z_i)^T Bbar(s'_j), without gradient
    :param bootstrap_weights: (n,) gamma_i: gamma times the discount of s'_i (0 after a terminal)
    """
    m = forward @ backward.T
    off_diagonal = 0.5 * _off_diagonal_mean((m - bootstrap_weights[:, None] * target_m).pow(2)).sum()
    diagonal = -m.diagonal(dim1=-2, dim2=-1).mean(-1).sum()
    return off_diagonal, diagonal


def orthonormality_loss(backward: torch.Tensor) -> torch.Tensor:
    """||E_rho[B B^T] - I||^2 on a batch of independent states (weighted by ``ortho_coef``).

    The estimate is mean_{i != j} (B_i . B_j)^2 - 2 mean_i |B_i|^2 + d: controllable_agent's term plus the
    constant d, which has no gradient and makes the term 0 in expectation when B is orthonormal under rho.

    :param backward: (n, d) online B(s'), the same tensor as in :func:`fb_loss`
    """
    cov = backward @ backward.T
    return _off_diagonal_mean(cov.pow(2)) - 2 * cov.diagonal().mean() + backward.shape[-1]


class FBTD3(TaskConditionedTD3):
    """Forward-Backward representations with a TD3 actor (Touati et al., 2023), as controllable_agent trains them.

    F(s, a, z) and B(s) are trained so that F(s, a, z)^T B(s') rho(ds') is the successor measure of pi_z, and
    pi_z maximises F(s, a, z)^T z, the Q-value of every reward whose task is z (z_r = E_rho[r(s) B(s)]). Per
    gradient step: the FB loss with B's orthonormality term (one step of F and B), then the actor step on
    the same z, then the Polyak update of both targets.

    :param dataset: reward-free :class:`OfflineDataset`; ``learn()`` is then offline
    :param z_dim: d, the dimension of z, F and B (reference: 50; 100 for the maze)
    :param mix_ratio: share of the training z that are L2n(B(s)) of random dataset states s instead of
        Gaussian directions on the sqrt(d) sphere (reference: 0.5)
    :param ortho_coef: weight of B's orthonormality term (reference: 1)
    """

    policy_aliases: ClassVar[dict[str, type]] = {"MlpPolicy": FBTD3Policy}
    # SB3's TD3 declares these as its TD3Policy and ContinuousCritic, which ours do not derive from
    policy: FBTD3Policy  # type: ignore[assignment]
    critic: ConditionedCritic  # type: ignore[assignment]
    critic_target: ConditionedCritic  # type: ignore[assignment]

    def __init__(self, policy: str | type[FBTD3Policy], env: GymEnv | str | None,
                 dataset: OfflineDataset | None = None, z_dim: int = 50, mix_ratio: float = 0.5,
                 ortho_coef: float = 1.0, **kwargs: Any) -> None:
        if z_dim < 1:
            raise ValueError(f"z_dim must be >= 1, got {z_dim}")
        if not 0.0 <= mix_ratio <= 1.0:
            raise ValueError(f"mix_ratio must be in [0, 1], got {mix_ratio}")
        init = kwargs.pop("_init_setup_model", True)
        super().__init__(policy, env, dataset=dataset, _init_setup_model=False, **kwargs)
        self.z_dim, self.mix_ratio, self.ortho_coef = z_dim, mix_ratio, ortho_coef
        if init:
            self._setup_model()

    # --- ConditionedTD3 hooks --------------------------------------------------------------

    def _condition_dim(self) -> int:
        return self.z_dim

    def _policy_kwargs(self) -> dict[str, Any]:
        return {"obs_dim": self.obs_dim, "z_dim": self.z_dim}

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "actor.optimizer", "critic.optimizer", "policy.backward_net.optimizer"], []

    def _exploration_condition(self, n: int) -> np.ndarray:
        """z from the prior only (the reference's online agent), one per episode."""
        return normalize_task(torch.randn(n, self.z_dim), center=False).numpy()

    # --- training --------------------------------------------------------------------------

    @torch.no_grad()
    def sample_z(self, observations: torch.Tensor) -> torch.Tensor:
        """(n, d) training tasks: Gaussian directions on the sqrt(d) sphere, a ``mix_ratio`` share replaced
        by L2n(B(s)) of the states s of a permutation of the batch (online B, as controllable_agent)."""
        n = len(observations)
        backward = self.policy.backward_net(observations[torch.randperm(n, device=observations.device)])
        return sample_tasks(n, backward, self.mix_ratio, center=False, whiten=False)

    def fb_losses(self, batch: TransitionBatch, z: torch.Tensor) -> dict[str, torch.Tensor]:
        """The FB loss terms of ``batch`` for tasks ``z``: ``fb_offdiag`` and ``fb_diag`` (:func:`fb_loss`,
        the target from the target networks at a' = pi(s', z) with clipped noise, under no_grad) and
        ``ortho_loss`` (:func:`orthonormality_loss` of the online B(s')); and ``fb_mass``, the diagnostic
        mean_{i != j} M_k[i, j] over twins: the successor measure's total mass E_rho[F^T B], 1 / (1 - gamma) for
        every (s, a) once F has converged. Until it has, the mass varies with the action and the reward-mean part
        of z_r (mean r times E_rho[B]) moves the greedy action."""
        policy, next_obs = self.policy, batch.next_observations
        with torch.no_grad():
            next_oz = torch.cat([next_obs, z], -1)
            next_actions = smoothed_action(self.actor(next_oz), self.target_policy_noise, self.target_noise_clip)
            target_m = (policy.critic_target(next_oz, next_actions) @ policy.backward_target(next_obs).T).min(0).values
        forward = self.critic(torch.cat([batch.observations, z], -1), batch.actions)
        backward = policy.backward_net(next_obs)
        off_diagonal, diagonal = fb_loss(forward, backward, target_m, self.gamma * batch.discounts)
        with torch.no_grad():  # mean_{i != j} F_i . B_j = (sum_i F_i . sum_j B_j - sum_i F_i . B_i) / (n (n - 1))
            n = len(backward)
            pairs = forward.sum(1) @ backward.sum(0) - (forward * backward).sum((-2, -1))
            mass = (pairs / (n * (n - 1))).mean()
        return {"fb_offdiag": off_diagonal, "fb_diag": diagonal, "ortho_loss": orthonormality_loss(backward),
                "fb_mass": mass}

    def _gradient_step(self, batch: TransitionBatch) -> dict[str, torch.Tensor]:
        """One TD3 step (SB3's ``TD3.train`` order): F and B on the FB loss with B's orthonormality term, then
        (every ``policy_delay``-th step) the actor on -mean_i min_k F_k(s_i, a_i, z_i)^T z_i, a_i = pi(s_i, z_i)
        with clipped noise, and the Polyak updates of both targets."""
        policy, obs = self.policy, batch.observations
        z = self.sample_z(obs)
        # F and B: one step of both on the FB loss (Touati et al., 2023) and B's orthonormality term
        logs = self.fb_losses(batch, z)
        loss = logs["fb_offdiag"] + logs["fb_diag"] + self.ortho_coef * logs["ortho_loss"]
        optimize(loss, self.critic.optimizer, policy.backward_net.optimizer)
        logs = {**{k: v.detach() for k, v in logs.items()}, "fb_loss": loss.detach()}
        if self._actor_due():
            # Actor: ascend F(s, a, z)^T z of the lower twin at the smoothed action; then both targets follow
            oz = torch.cat([obs, z], -1)
            _, q = policy_q(self.actor, self.critic, oz, lambda actions: (self.critic(oz, actions) * z).sum(-1),
                            (self.target_policy_noise, self.target_noise_clip))
            actor_loss = -q.min(0).values.mean()
            optimize(actor_loss, self.actor.optimizer)
            soft_update(self.critic, self.critic_target, self.tau)
            soft_update(policy.backward_net, policy.backward_target, self.tau)
            logs.update(actor_loss=actor_loss.detach(), q=q.detach().mean())
        return logs

    # --- zero-shot surface -----------------------------------------------------------------

    @torch.no_grad()
    def infer_task(self, next_observations: np.ndarray, rewards: np.ndarray, normalize: bool = True) -> np.ndarray:
        """z_r = mean_i r_i B(s'_i), the sample estimate of E_rho[r(s) B(s)] (Touati et al., 2023), with the
        online B; with ``normalize``, projected on the sqrt(d) sphere (its scale does not change pi_z).

        For a reward linear in B, r = B(s)^T z0, this is E_rho[B B^T] z0 (the uncentred second moment): z0
        itself when B is orthonormal.
        A reward that is 0 on every sample gives z = 0 (no direction to prefer).

        :return: (d,) float32
        """
        next_obs = self.as_states(next_observations)
        r = self._to_tensor(rewards).reshape(-1)
        if len(r) != len(next_obs):
            raise ValueError(f"{len(next_obs)} observations but {len(r)} rewards")
        z = (r[:, None] * self.policy.backward_net(next_obs)).mean(0)
        if normalize:
            z = normalize_task(z, center=False)
        return z.cpu().numpy()

    @torch.no_grad()
    def backward(self, observations: np.ndarray) -> np.ndarray:
        """B(s) (n, d), each row of norm sqrt(d)."""
        return self.policy.backward_net(self.as_states(observations)).cpu().numpy()

    @torch.no_grad()
    def successor_mass(self, observations: np.ndarray, states: np.ndarray, task: np.ndarray | None = None
                       ) -> np.ndarray:
        """F(s, pi(s, z), z)^T E_rho[B] (n,) of the smaller twin, rho being ``states`` (e.g. the dataset's next
        observations): the successor measure's total mass, 1 / (1 - gamma) for every s once F and B have
        converged. Far from it, z's component along E_rho[B] (every reward's mean) moves the greedy action: a
        check of FB's training, as SC's psi sums to 1 / (1 - gamma) by construction."""
        obs = self.as_states(observations)
        mean_b = self.policy.backward_net(self.as_states(states)).mean(0)
        oz = torch.cat([obs, self._task_tensor(len(obs), task)], -1)
        return (self.critic(oz, self.actor(oz)) @ mean_b).min(0).values.cpu().numpy()

    @torch.no_grad()
    def q_values(self, observations: np.ndarray, task: np.ndarray | None = None) -> np.ndarray:
        """F(s, pi(s, z), z)^T z (n,) for ``task`` (or the task of :meth:`set_task`): the smaller twin."""
        obs = self.as_states(observations)
        z = self._task_tensor(len(obs), task)
        oz = torch.cat([obs, z], -1)
        return (self.critic(oz, self.actor(oz)) * z).sum(-1).min(0).values.cpu().numpy()
