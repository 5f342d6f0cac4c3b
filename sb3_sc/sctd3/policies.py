"""Networks of SCTD3: goal reacher, latent encoder, clustering and the USFA (psi(s, a; w) and actor pi(s; w))."""

from __future__ import annotations

import warnings
from typing import Any, ClassVar

import gymnasium as gym
import torch
from stable_baselines3.common.type_aliases import Schedule

from sb3_sc.common.networks import optimizer_factory, split_net_arch
from sb3_sc.common.options import rename_policy_kwargs
from sb3_sc.common.policies import ConditionedPolicy
from sb3_sc.features.base import FeatureLearner, feature_learner, feature_options
from sb3_sc.features.clustering import Clustering, KCenters, OnlineKMeans
from sb3_sc.goal.reacher import GoalReacher
from sb3_sc.sctd3.usfa import USFA

CLUSTERINGS = ("kmeans", "kcenters", None)
ARCHITECTURE = ("hidden_dim", "branch_dim", "encoder_hidden_dim", "feature_lr_coef", "net_arch", "optimizer_class",
                "optimizer_kwargs")
"""The ``policy_kwargs`` a user sets: the networks' sizes and optimisers."""
MOVED_POLICY_KWARGS = {"graph_kwargs": "graph", "temporal_kwargs": "temporal"}  # now features_kwargs


def split_policy_kwargs(owner: str, policy_kwargs: dict[str, Any] | None,
                        warn: bool = True) -> tuple[dict[str, Any], dict[str, Any]]:
    """``policy_kwargs`` as (the architecture, the feature learner's options that moved out of it).

    :raises ValueError: a key that is not the policy's (an algorithm option), naming where it goes
    """
    architecture: dict[str, Any] = {}
    moved: dict[str, Any] = {}
    for key, value in (rename_policy_kwargs(owner, policy_kwargs, warn, stacklevel=5) or {}).items():
        if key in MOVED_POLICY_KWARGS:
            if warn:
                warnings.warn(f"{owner}: policy_kwargs['{key}'] is deprecated: pass features_kwargs instead",
                              FutureWarning, stacklevel=4)
            moved.update(value or {})
        elif key in ARCHITECTURE:
            architecture[key] = value
        else:
            raise ValueError(f"{owner}: policy_kwargs has no key {key!r}: they set the networks "
                             f"({', '.join(ARCHITECTURE)}); the algorithm's options are {owner}'s own "
                             "(goal_reacher_kwargs, features_kwargs, clustering_kwargs, ...)")
    return architecture, moved


class SCTD3Policy(ConditionedPolicy):
    """All networks of Algorithm 1. Observations are ``[s, w]`` (the task appended).

    The user-facing arguments (``policy_kwargs``) are the sizes and optimisers; :class:`~sb3_sc.SCTD3` passes
    the rest from its own options.

    :param hidden_dim: hidden units of psi, the actor and the goal reacher (paper: 1024)
    :param branch_dim: units of each pre-processing branch (paper: 512)
    :param encoder_hidden_dim: hidden units of the latent encoder (paper: 512)
    :param feature_lr_coef: the encoder learns at this multiple of the base learning rate (5 in controllable_agent)
    :param net_arch: SB3's: hidden widths of the heads after the two input branches, one list for every
        actor and critic (the USFA's and the goal reacher's), or ``dict(pi=[...], qf=[...])`` (default: one
        layer of ``hidden_dim``, the paper's)
    :param optimizer_class: SB3's, for every network (default Adam, fused)
    :param optimizer_kwargs: SB3's, passed to every optimiser
    :param obs_dim: dimension of s (set by SCTD3, as the options below)
    :param features: the feature learner's name (:data:`~sb3_sc.features.FEATURE_LEARNERS`)
    :param clustering: ``"kmeans"``, ``"kcenters"`` or None (SF: the latent itself is the reward feature)
    :param goal_reacher_kwargs: GoalReacher arguments; None: no goal reacher
    :param features_kwargs: the feature learner's own arguments
    :param clustering_kwargs: OnlineKMeans arguments (``alpha``, ``reseed_after``)
    :param usfa_kwargs: USFA arguments (tau, target_policy_noise, target_noise_clip)
    """

    encoder: FeatureLearner
    usfa_class: ClassVar[type[USFA]] = USFA  # a study may train its actor otherwise

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        lr_schedule: Schedule,
        obs_dim: int,
        features: str = "minpath",
        clustering: str | None = "kmeans",
        n_clusters: int = 100,
        latent_dim: int = 50,
        gamma: float = 0.99,
        hidden_dim: int = 256,
        branch_dim: int = 128,
        encoder_hidden_dim: int = 256,
        feature_lr_coef: float = 5.0,
        goal_reacher_kwargs: dict[str, Any] | None = None,
        features_kwargs: dict[str, Any] | None = None,
        clustering_kwargs: dict[str, Any] | None = None,
        usfa_kwargs: dict[str, Any] | None = None,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        optimizer_class: type[torch.optim.Optimizer] = torch.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(observation_space, action_space, optimizer_class=optimizer_class,
                         optimizer_kwargs=optimizer_kwargs, squash_output=True)
        learner = feature_learner(features)
        if clustering not in CLUSTERINGS:
            raise ValueError(f"Unknown clustering {clustering!r}: expected one of {CLUSTERINGS}")
        if goal_reacher_kwargs is None and learner.needs_goal_reacher:
            raise ValueError(f"features={features!r} learns its latent from a goal reacher: goal_reacher_kwargs "
                             "must be given")
        self.obs_dim, self.features_name, self.clustering_name = obs_dim, features, clustering
        self.n_clusters, self.latent_dim, self.gamma = n_clusters, latent_dim, gamma
        self.hidden_dim, self.branch_dim, self.encoder_hidden_dim = hidden_dim, branch_dim, encoder_hidden_dim
        self.feature_lr_coef = feature_lr_coef
        self.goal_reacher_kwargs = None if goal_reacher_kwargs is None else dict(goal_reacher_kwargs)
        self.features_kwargs = dict(features_kwargs or {})
        self.clustering_kwargs = dict(clustering_kwargs or {})
        self.usfa_kwargs = dict(usfa_kwargs or {})
        self.net_arch = net_arch
        self.task_dim = n_clusters if clustering else latent_dim
        expected = obs_dim + self.task_dim
        if observation_space.shape != (expected,):
            raise ValueError(f"policy observation space must be (obs_dim + task_dim,) = ({expected},), "
                             f"got {observation_space.shape}")
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        lr = lr_schedule(1)
        act_dim = int(self.action_space.shape[0])
        pi_arch, qf_arch = split_net_arch(self.net_arch)
        make_optimizer = optimizer_factory(self.optimizer_class, self.optimizer_kwargs)
        self.goal_reacher = None
        if self.goal_reacher_kwargs is not None:
            kwargs = {"gamma": self.gamma, **self.goal_reacher_kwargs}
            self.goal_reacher = GoalReacher(self.obs_dim, act_dim, self.hidden_dim, self.branch_dim,
                                            learning_rate=lr, actor_arch=pi_arch, critic_arch=qf_arch,
                                            optimizer=make_optimizer, **kwargs)
        options = {k: v for k, v in self.features_kwargs.items() if not (k == "gamma" and v is None)}
        if "gamma" in feature_options(self.features_name):
            options.setdefault("gamma", self.gamma)
        self.encoder = feature_learner(self.features_name)(self.obs_dim, self.latent_dim, self.encoder_hidden_dim,
                                                           lr * self.feature_lr_coef, make_optimizer, **options)
        self.clusterer: Clustering | None = None
        if self.clustering_name == "kmeans":
            self.clusterer = OnlineKMeans(self.n_clusters, self.latent_dim, **self.clustering_kwargs)
        elif self.clustering_name == "kcenters":
            self.clusterer = KCenters(self.n_clusters, self.latent_dim)
        self.usfa = self.usfa_class(self.obs_dim, self.task_dim, act_dim, self.hidden_dim, self.branch_dim,
                         clustered=self.clusterer is not None, gamma=self.gamma, learning_rate=lr,
                         actor_arch=pi_arch, critic_arch=qf_arch, optimizer=make_optimizer, **self.usfa_kwargs)
        self.actor, self.critic, self.critic_target = self.usfa.actor, self.usfa.critic, self.usfa.critic_target
        self._register_load_state_dict_pre_hook(_usfa_keys)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data: dict[str, Any] = {"observation_space": self.observation_space, "action_space": self.action_space}
        data.update(obs_dim=self.obs_dim, features=self.features_name, clustering=self.clustering_name,
                    n_clusters=self.n_clusters, latent_dim=self.latent_dim, gamma=self.gamma,
                    hidden_dim=self.hidden_dim, branch_dim=self.branch_dim,
                    encoder_hidden_dim=self.encoder_hidden_dim, feature_lr_coef=self.feature_lr_coef,
                    goal_reacher_kwargs=self.goal_reacher_kwargs, features_kwargs=self.features_kwargs,
                    clustering_kwargs=self.clustering_kwargs, net_arch=self.net_arch,
                    optimizer_class=self.optimizer_class, optimizer_kwargs=self.optimizer_kwargs,
                    usfa_kwargs=self.usfa_kwargs, lr_schedule=self._dummy_schedule)
        return data

    def optimizers(self) -> list[tuple[torch.optim.Optimizer, float]]:
        reacher = [] if self.goal_reacher is None else [(opt, 1.0) for opt in self.goal_reacher.optimizers()]
        return [*((opt, 1.0) for opt in self.usfa.optimizers()), (self.encoder.optimizer, self.feature_lr_coef),
                *reacher]

    @property
    def clustered(self) -> bool:
        return self.clusterer is not None

    def reward_features(self, obs: torch.Tensor) -> torch.Tensor:
        """phi(s): one-hot clusters of varphi(s) (SC), or varphi(s) itself (SF)."""
        latent = self.encoder(obs).float()
        return self.clusterer.one_hot(latent) if self.clusterer is not None else latent

    def successor(self, obs_task: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Twin psi(s, a; w), shape (2, B, d) (:meth:`USFA.successor`)."""
        return self.usfa.successor(obs_task, actions)


def _usfa_keys(state_dict: dict[str, Any], prefix: str, *_: Any) -> None:
    """Checkpoints saved before the USFA module hold its networks only as ``actor``, ``critic`` and
    ``critic_target`` (today's aliases): load them into the module too."""
    for key in [k for k in state_dict if k.startswith(prefix)]:
        if key[len(prefix):].split(".")[0] in ("actor", "critic", "critic_target"):
            state_dict.setdefault(f"{prefix}usfa.{key[len(prefix):]}", state_dict[key])
