"""Networks of SCTD3: goal reacher, latent encoder, clustering and the USFA (psi(s, a; w) and actor pi(s; w))."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import torch
from stable_baselines3.common.type_aliases import Schedule

from sb3_sc.common.networks import optimizer_factory, split_net_arch
from sb3_sc.common.policies import ConditionedPolicy
from sb3_sc.features.clustering import Clustering, KCenters, OnlineKMeans
from sb3_sc.features.encoders import GraphEncoder, LaplacianEncoder, MinpathEncoder, TemporalEncoder
from sb3_sc.goal.reacher import GoalReacher
from sb3_sc.sctd3.usfa import USFA

FEATURES = ("minpath", "graph", "temporal", "laplacian")
GOAL_FEATURES = ("minpath", "graph")  # the feature learners fed by a goal reacher
CLUSTERINGS = ("kmeans", "kcenters", None)


def trains_goal_reacher(features: str, with_goal_reacher: bool | None) -> bool:
    """Whether a model with these ``features`` trains a goal reacher: always for those fed by one, else when
    asked (``with_goal_reacher=True``: for the planning agent)."""
    return features in GOAL_FEATURES or bool(with_goal_reacher)


class SCTD3Policy(ConditionedPolicy):
    """All networks of Algorithm 1. Observations are ``[s, w]`` (the task appended).

    :param features: ``"minpath"`` (latent of Eq. 9, fed by a goal reacher), ``"graph"`` (Eq. 9 with the
        route length through the data's graph of cells, :class:`~sb3_sc.features.GraphEncoder`), ``"temporal"``
        (an offline temporal distance, :class:`~sb3_sc.features.TemporalEncoder`: no goal reacher) or ``"laplacian"``
    :param clustering: ``"kmeans"``, ``"kcenters"`` or None (SF: the latent itself is the reward feature)
    :param n_clusters: number of clusters d (the task dim when clustered)
    :param latent_dim: latent dim n (the task dim when not clustered)
    :param hidden_dim: hidden units of psi, the actor and the goal reacher (paper: 1024)
    :param feature_dim: units of each pre-processing branch (paper: 512)
    :param encoder_hidden_dim: hidden units of the latent encoder (paper: 512)
    :param feature_lr_coef: the encoder learns at this multiple of the base learning rate (5 in controllable_agent)
    :param kmeans_reseed_after: see :class:`~sb3_sc.features.OnlineKMeans`
    :param goal_kwargs: GoalReacher arguments (gamma, goal_mix, max_steps, ...)
    :param graph_kwargs: GraphEncoder arguments (n_cells, graph_start, rebuild_every, ...; ``features="graph"``)
    :param temporal_kwargs: TemporalEncoder arguments (gamma, default the model's; expectile, ...;
        ``features="temporal"``)
    :param with_goal_reacher: train a goal reacher (Eq. 5's goal-conditioned TD3) beside the latent. None:
        where the feature learner needs one (``"minpath"``, ``"graph"``); True with ``"temporal"`` or
        ``"laplacian"``: for the planning agent (:class:`~sb3_sc.HierarchicalSC`) to drive, the latent
        learned without it
    :param net_arch: SB3's: hidden widths of the heads after the two input branches, one list for every
        actor and critic (the USFA's and the goal reacher's), or ``dict(pi=[...], qf=[...])`` (default: one
        layer of ``hidden_dim``, the paper's)
    :param optimizer_class: SB3's, for every network (default Adam, fused)
    :param optimizer_kwargs: SB3's, passed to every optimiser
    :param usfa_kwargs: USFA arguments (tau, target_policy_noise, target_noise_clip, bc_alpha)
    """

    encoder: MinpathEncoder | TemporalEncoder | LaplacianEncoder

    def __init__(
        self,
        observation_space: gym.spaces.Box,
        action_space: gym.spaces.Box,
        lr_schedule: Schedule,
        obs_dim: int,
        features: str = "minpath",
        clustering: str | None = "kmeans",
        n_clusters: int = 50,
        latent_dim: int = 50,
        gamma: float = 0.99,
        hidden_dim: int = 256,
        feature_dim: int = 128,
        encoder_hidden_dim: int = 256,
        feature_lr_coef: float = 5.0,
        kmeans_alpha: float = 0.1,
        kmeans_reseed_after: int | None = 100,
        goal_kwargs: dict[str, Any] | None = None,
        graph_kwargs: dict[str, Any] | None = None,
        temporal_kwargs: dict[str, Any] | None = None,
        with_goal_reacher: bool | None = None,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        optimizer_class: type[torch.optim.Optimizer] = torch.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        usfa_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(observation_space, action_space, optimizer_class=optimizer_class,
                         optimizer_kwargs=optimizer_kwargs, squash_output=True)
        if features not in FEATURES:
            raise ValueError(f"Unknown features {features!r}: expected one of {FEATURES}")
        if clustering not in CLUSTERINGS:
            raise ValueError(f"Unknown clustering {clustering!r}: expected one of {CLUSTERINGS}")
        self.obs_dim, self.features_name, self.clustering_name = obs_dim, features, clustering
        self.n_clusters, self.latent_dim, self.gamma = n_clusters, latent_dim, gamma
        self.hidden_dim, self.feature_dim, self.encoder_hidden_dim = hidden_dim, feature_dim, encoder_hidden_dim
        self.feature_lr_coef, self.kmeans_alpha, self.kmeans_reseed_after = (feature_lr_coef, kmeans_alpha,
                                                                             kmeans_reseed_after)
        self.goal_kwargs = dict(goal_kwargs or {})
        self.graph_kwargs = dict(graph_kwargs or {})
        self.temporal_kwargs = dict(temporal_kwargs or {})
        self.net_arch = net_arch
        self.usfa_kwargs = dict(usfa_kwargs or {})
        if self.graph_kwargs and features != "graph":
            raise ValueError(f"graph_kwargs are GraphEncoder arguments (features='graph'), not for {features!r}")
        if self.temporal_kwargs and features != "temporal":
            raise ValueError(f"temporal_kwargs are TemporalEncoder arguments (features='temporal'), "
                             f"not for {features!r}")
        if with_goal_reacher is False and features in GOAL_FEATURES:
            raise ValueError(f"features={features!r} learns its latent from a goal reacher: "
                             "with_goal_reacher=False is only for 'temporal' and 'laplacian'")
        self.with_goal_reacher = with_goal_reacher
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
        if trains_goal_reacher(self.features_name, self.with_goal_reacher):
            kwargs = {"gamma": self.gamma, **self.goal_kwargs}
            self.goal_reacher = GoalReacher(self.obs_dim, act_dim, self.hidden_dim, self.feature_dim,
                                            learning_rate=lr, actor_arch=pi_arch, critic_arch=qf_arch,
                                            optimizer=make_optimizer, **kwargs)
        if self.features_name == "graph":
            self.encoder = GraphEncoder(self.obs_dim, self.latent_dim, self.encoder_hidden_dim,
                                        lr * self.feature_lr_coef, **self.graph_kwargs)
        elif self.features_name == "minpath":
            self.encoder = MinpathEncoder(self.obs_dim, self.latent_dim, self.encoder_hidden_dim,
                                          lr * self.feature_lr_coef)
        elif self.features_name == "temporal":
            self.encoder = TemporalEncoder(self.obs_dim, self.latent_dim, self.encoder_hidden_dim,
                                           lr * self.feature_lr_coef, **{"gamma": self.gamma, **self.temporal_kwargs})
        else:
            self.encoder = LaplacianEncoder(self.obs_dim, self.latent_dim, self.encoder_hidden_dim,
                                            lr * self.feature_lr_coef)
        trained = [p for group in self.encoder.optimizer.param_groups for p in group["params"]]
        self.encoder.optimizer = make_optimizer(trained, lr * self.feature_lr_coef)  # SB3's optimizer_class
        self.clusterer: Clustering | None = None
        if self.clustering_name == "kmeans":
            self.clusterer = OnlineKMeans(self.n_clusters, self.latent_dim, self.kmeans_alpha,
                                          self.kmeans_reseed_after)
        elif self.clustering_name == "kcenters":
            self.clusterer = KCenters(self.n_clusters, self.latent_dim)
        self.usfa = USFA(self.obs_dim, self.task_dim, act_dim, self.hidden_dim, self.feature_dim,
                         clustered=self.clusterer is not None, gamma=self.gamma, learning_rate=lr,
                         actor_arch=pi_arch, critic_arch=qf_arch, optimizer=make_optimizer, **self.usfa_kwargs)
        self.actor, self.critic, self.critic_target = self.usfa.actor, self.usfa.critic, self.usfa.critic_target
        self._register_load_state_dict_pre_hook(_usfa_keys)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data: dict[str, Any] = {"observation_space": self.observation_space, "action_space": self.action_space}
        data.update(obs_dim=self.obs_dim, features=self.features_name, clustering=self.clustering_name,
                    n_clusters=self.n_clusters, latent_dim=self.latent_dim, gamma=self.gamma,
                    hidden_dim=self.hidden_dim, feature_dim=self.feature_dim,
                    encoder_hidden_dim=self.encoder_hidden_dim, feature_lr_coef=self.feature_lr_coef,
                    kmeans_alpha=self.kmeans_alpha, kmeans_reseed_after=self.kmeans_reseed_after,
                    goal_kwargs=self.goal_kwargs, graph_kwargs=self.graph_kwargs,
                    temporal_kwargs=self.temporal_kwargs, with_goal_reacher=self.with_goal_reacher,
                    net_arch=self.net_arch,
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
