"""Study levers: SCTD3 options that studies measured and found to give nothing, kept here for those studies.

``LeverSCTD3`` is SCTD3 with six more options; the library's SCTD3 behaves as each at its neutral value.
What each lever was measured to do is in the CHANGELOG (0.2.0, "Removed") and the study's results folder:

- ``goal_max_steps``: the goal reacher's distances capped at this many steps (neutral: 1,000);
  results/goal_max_steps_cheetah.
- ``bc_alpha``: the USFA's actor by TD3+BC (Fujimoto & Gu, 2021): -alpha Q / mean|Q| + ||pi(s; w) - a||^2
  (neutral: None, plain TD3); results/bc_alpha_cheetah, results/maze_bc_branch.
- ``cql_alpha``: psi by conservative Q-learning (CQL(H), Kumar et al., 2020) on Q = psi.w: Eq. (7)'s loss plus
  alpha (logsumexp_a Q(s, a; w) - Q(s, a_data; w)) / mean|Q| over uniform actions and pi's (neutral: None);
  results/maze_bc_branch.
- ``psi_sees_features``: psi's heads also see the state's reward features, psi(s, phi(s), a; w), so that psi can
  change sharply at a cluster's edge where it is smooth in s (neutral: False); results/learning_curves,
  ``maze-sc-psi-phi``.
- ``feature_steps``: the goal reacher, encoder and clusters freeze after this many gradient steps
  (neutral: None, never).
- ``phase_steps``: (g, e, c), the sequential schedule: the goal reacher alone for g gradient steps, then the
  encoder for e, the clusters for c, then the USFA (neutral: None, all four at every step);
  benchmarks/studies/latent_quality.py measures a latent after g + e steps with it.

Use from a study script beside it in ``benchmarks/studies/`` (its folder is on ``sys.path``)::

    from levers import LeverSCTD3
    model = LeverSCTD3("MlpPolicy", env, dataset=data, phase_steps=(10_000, 2_000, 0))
"""

from __future__ import annotations

import copy
import inspect
from collections.abc import Callable
from typing import Any, ClassVar

import torch

from sb3_sc import SCTD3
from sb3_sc.common.networks import ConditionedCritic, adam, smoothed_action
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.sctd3.policies import SCTD3Policy
from sb3_sc.sctd3.usfa import USFA


class LeverUSFA(USFA):
    """The USFA whose actor learns by TD3+BC (Fujimoto & Gu, 2021) when ``bc_alpha`` is set, whose psi is
    conservative (CQL(H), Kumar et al., 2020) when ``cql_alpha`` is, and whose psi heads also see phi(s) with
    ``sees_features`` (the actor does not).

    :param bc_alpha: alpha of -alpha Q / mean|Q| + ||pi(s; w) - a||^2 (2.5 is theirs); None: plain TD3
    :param cql_alpha: the weight of :meth:`conservative_penalty` beside Eq. (7)'s loss; None: none
    :param cql_actions: uniform actions, and as many of pi(s; w) with TD3's smoothing noise, per state
    :param sees_features: psi's heads take ``[s, phi(s), w]``; the owner sets ``state_features`` (s -> phi(s))
    """

    def __init__(self, *args: Any, bc_alpha: float | None = None, cql_alpha: float | None = None,
                 cql_actions: int = 5, sees_features: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.bc_alpha, self.cql_alpha, self.cql_actions = bc_alpha, cql_alpha, cql_actions
        self.sees_features = sees_features
        self.state_features: Callable[[torch.Tensor], torch.Tensor] | None = None
        if sees_features:  # the same heads over the wider state [s, phi(s)]
            sizes = inspect.signature(USFA.__init__).bind(self, *args, **kwargs)
            sizes.apply_defaults()
            a = sizes.arguments
            self.critic = ConditionedCritic(a["obs_dim"] + a["task_dim"], a["task_dim"], a["action_dim"],
                                            a["task_dim"], a["hidden_dim"], a["branch_dim"], net_arch=a["critic_arch"])
            self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
            self.critic.optimizer = (a["optimizer"] or adam)(self.critic.parameters(), a["learning_rate"])

    def successor(self, obs_task: torch.Tensor, actions: torch.Tensor, target: bool = False) -> torch.Tensor:
        if not self.sees_features:
            return super().successor(obs_task, actions, target)
        if self.state_features is None:
            raise RuntimeError("sees_features: set state_features (s -> phi(s)) before psi is called")
        s = obs_task[..., :self.obs_dim]
        with torch.no_grad():
            phi = self.state_features(s)
        return super().successor(torch.cat([s, phi, obs_task[..., self.obs_dim:]], -1), actions, target)

    def successor_loss(self, obs_task: torch.Tensor, batch: TransitionBatch, target: torch.Tensor) -> torch.Tensor:
        loss = super().successor_loss(obs_task, batch, target)
        return loss if self.cql_alpha is None else loss + self.cql_alpha * self.conservative_penalty(obs_task, batch)

    def conservative_penalty(self, obs_task: torch.Tensor, batch: TransitionBatch) -> torch.Tensor:
        """Per twin, logsumexp of Q(s, a; w) over the sampled actions minus Q(s, a_data; w), mean over states,
        summed over twins, divided by mean|Q(s, a_data; w)| (no gradient: alpha does not scale with the reward)."""
        n, (b, action_dim) = self.cql_actions, batch.actions.shape
        with torch.no_grad():
            uniform = torch.rand(n, b, action_dim, device=obs_task.device) * 2.0 - 1.0
            own = smoothed_action(self.actor(obs_task).expand(n, b, action_dim), *self.smoothing)
        actions = torch.cat([uniform, own]).reshape(2 * n * b, action_dim)
        q = self.q_values(obs_task.repeat(2 * n, 1), actions).reshape(2, 2 * n, b)
        q_data = self.q_values(obs_task, batch.actions)
        gap = torch.logsumexp(q, 1) - q_data
        return gap.mean(1).sum() / q_data.abs().mean().detach().clamp_min(1e-6)

    def actor_loss(self, q: torch.Tensor, actions: torch.Tensor, batch: TransitionBatch) -> torch.Tensor:
        if self.bc_alpha is None:
            return super().actor_loss(q, actions, batch)
        return -self.bc_alpha * q.mean() / q.abs().mean().detach().clamp_min(1e-6) \
            + (actions - batch.actions).pow(2).mean()


class LeverSCTD3Policy(SCTD3Policy):
    usfa_class: ClassVar[type[USFA]] = LeverUSFA

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.usfa.state_features = self.reward_features  # read by psi only when it sees the features


class LeverSCTD3(SCTD3):
    """SCTD3 with the study levers (see the module docstring).

    :param goal_max_steps: the goal reacher's step cap
    :param bc_alpha: TD3+BC's alpha for the USFA's actor (None: plain TD3)
    :param cql_alpha: CQL's alpha for psi (None: plain Eq. 7)
    :param psi_sees_features: psi's heads also see phi(s)
    :param feature_steps: freeze the goal reacher, encoder and clusters after this many gradient steps
    :param phase_steps: (g, e, c) of the sequential schedule
    """

    policy_aliases: ClassVar[dict[str, type]] = {"MlpPolicy": LeverSCTD3Policy}

    def __init__(self, *args: Any, goal_max_steps: int = 1000, bc_alpha: float | None = None,
                 cql_alpha: float | None = None, psi_sees_features: bool = False, feature_steps: int | None = None,
                 phase_steps: tuple[int, int, int] | None = None, **kwargs: Any) -> None:
        if phase_steps is not None:
            phase_steps = tuple(phase_steps)  # type: ignore[assignment]
            if len(phase_steps) != 3 or min(phase_steps) < 0:
                raise ValueError(f"phase_steps must be 3 non-negative step counts, got {phase_steps}")
            if feature_steps is not None:
                raise ValueError("feature_steps does nothing under phase_steps (the phases decide what trains): "
                                 "pass one of them")
        # one attribute: saved and loaded with the model, apart from the names SCTD3 itself refuses
        self.levers = {"goal_max_steps": goal_max_steps, "bc_alpha": bc_alpha, "cql_alpha": cql_alpha,
                       "psi_sees_features": psi_sees_features, "feature_steps": feature_steps,
                       "phase_steps": phase_steps}
        super().__init__(*args, **kwargs)

    def _goal_reacher_options(self) -> dict[str, Any] | None:
        options = super()._goal_reacher_options()
        return None if options is None else {**options, "max_steps": self.levers["goal_max_steps"]}

    def _usfa_options(self) -> dict[str, Any]:
        return {**super()._usfa_options(), "bc_alpha": self.levers["bc_alpha"],  # .get: branches saved before
                "cql_alpha": self.levers.get("cql_alpha"),  # these levers load
                "sees_features": self.levers.get("psi_sees_features", False)}

    def _phases(self) -> tuple[bool, bool, bool, bool]:
        n, feature_steps, phase_steps = self._n_updates, self.levers["feature_steps"], self.levers["phase_steps"]
        if phase_steps is None:
            learning = feature_steps is None or n < feature_steps
            return learning, learning, learning, True
        g, e, c = phase_steps
        if self.policy.goal_reacher is None:
            g = 0
        return n < g, g <= n < g + e, g + e <= n < g + e + c, n >= g + e + c
