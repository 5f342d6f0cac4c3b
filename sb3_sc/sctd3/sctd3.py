"""SCTD3: Successor Clusters learned offline with TD3 (Algorithm 1), acting zero-shot on any reward."""

from __future__ import annotations

import inspect
import warnings
from typing import Any, ClassVar

import numpy as np
import torch
from stable_baselines3.common.type_aliases import GymEnv, Schedule

from sb3_sc.common.conditioned import BASE_CHANGES, TaskConditionedTD3
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.networks import ConditionedCritic
from sb3_sc.common.options import Change, Moved, Removed, check_keys, upgrade
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.common.tasks import cluster_mean_task, normalize_task, sample_tasks
from sb3_sc.features.base import FeatureContext, feature_learner, feature_options
from sb3_sc.features.clustering import KCenters, OnlineKMeans
from sb3_sc.goal.reacher import check_goal_mix, default_goal_mix
from sb3_sc.sctd3.explain import Explanation, explain
from sb3_sc.sctd3.policies import SCTD3Policy, split_policy_kwargs

GOAL_REACHER_OPTIONS: dict[str, Any] = {"gamma": None, "goal_mix": None, "n_step": 1}
"""``goal_reacher_kwargs`` keys and defaults (``gamma`` None: the model's; ``goal_mix`` None:
:func:`~sb3_sc.goal.reacher.default_goal_mix`)."""
CLUSTERING_OPTIONS: dict[str | None, dict[str, Any]] = {
    "kmeans": {"alpha": 0.1, "reseed_after": 100},
    "kcenters": {"refit_every": 1_000, "n_points": 10_000},
    None: {},
}
"""``clustering_kwargs`` keys and defaults of each clustering."""
NUMBER_OPTIONS: dict[str, type] = {"n_clusters": int, "latent_dim": int, "batch_size": int, "learning_rate": float,
                                   "tau": float, "gamma": float, "mix_ratio": float}
"""Options that must be numbers (whole numbers: ``int``); ``learning_rate`` may be a schedule too."""
CLUSTER_STATS_STATES = 4_096
"""Dataset states the logged cluster statistics (``train/cluster_empty_fraction``, ``train/cluster_max_share``) are
measured on."""
STUDY_LEVER = ("a study lever, measured to give nothing; benchmarks/studies/levers.py keeps it (LeverSCTD3), with "
               "the CHANGELOG's measurements")
SC_CHANGES: dict[str, Change] = {
    "goal_gamma": Moved("goal_reacher_kwargs", "gamma"),
    "goal_mix": Moved("goal_reacher_kwargs", "goal_mix"),
    "goal_n_step": Moved("goal_reacher_kwargs", "n_step"),
    "kmeans_alpha": Moved("clustering_kwargs", "alpha"),
    "kmeans_reseed_after": Moved("clustering_kwargs", "reseed_after"),
    "kcenters_interval": Moved("clustering_kwargs", "refit_every"),
    "kcenters_points": Moved("clustering_kwargs", "n_points"),
    "goal_max_steps": Removed(1000, STUDY_LEVER),
    "bc_alpha": Removed(None, STUDY_LEVER),
    "feature_steps": Removed(None, STUDY_LEVER),
    "experimental": Removed({}, STUDY_LEVER),
    "schedule": Removed("joint", STUDY_LEVER),
    "phase_steps": Removed(None, STUDY_LEVER),
    "hindsight_ratio": Removed(0.0, "measured to give nothing on the maze"),
    "usfa_n_step": Removed(1, "measured to give nothing on the maze"),
    "psi_loss": Removed("mse", "measured to give nothing on the maze"),
}
"""SCTD3's options that moved (a warning, for one release) or went (see :mod:`sb3_sc.common.options`)."""


class SCTD3(TaskConditionedTD3):
    """Successor Clusters (SCs) with a TD3 actor, or successor features (SFs) when ``clustering=None``.

    ``features`` x ``clustering`` gives the paper's variants: SC+Minpath (default), SC+Laplacian
    (``features="laplacian"``), SF+Minpath and SF+Laplacian (``clustering=None``); ``features="graph"``
    fits the latent of Eq. (9) to route lengths through the data's graph of cells instead of the goal
    reacher's distances (:class:`~sb3_sc.features.GraphEncoder`); ``features="temporal"`` learns it
    as an offline temporal distance by expectile regression, with no goal reacher
    (:class:`~sb3_sc.features.TemporalEncoder`, HILP's phi).

    Every gradient step runs Algorithm 1's lines 4-7 in turn: the goal reacher's TD3 step, the
    encoder's, the clusters' update and the USFA's TD3 step (:class:`~sb3_sc.sctd3.usfa.USFA`).
    The defaults are the ``cpu`` preset's for the four-room maze (``make demo``).

    :param dataset: reward-free :class:`OfflineDataset`; ``learn()`` is then offline
    :param n_clusters: d, the number of clusters (= task dim for SC)
    :param latent_dim: n, the latent dim (= task dim for SF)
    :param features: the feature learner: ``"minpath"``, ``"graph"``, ``"temporal"`` or ``"laplacian"``
        (``"graph"`` and ``"temporal"`` learn offline only)
    :param clustering: ``"kmeans"`` (online non-stationary), ``"kcenters"`` (farthest-first) or None (SF)
    :param learning_rate: of every network (the encoder's at ``policy_kwargs["feature_lr_coef"]`` times it)
    :param mix_ratio: share of training tasks taken from the features of random dataset states (Section 4.3)
    :param goal_reacher_kwargs: the goal reacher (:class:`~sb3_sc.goal.GoalReacher`): ``gamma`` (None: the
        model's; its horizon bounds the distances it can measure), ``goal_mix`` (hindsight fractions of s',
        future states, random states; default (0.2, 0.5, 0.3) offline, which learns longer distances than the
        paper's (0.5, 0, 0.5), and the paper's online, whose batches carry no future states),
        ``n_step`` (steps of its TD targets; 1 is the paper's). ``"minpath"`` and ``"graph"`` always train one;
        with ``"temporal"`` or ``"laplacian"``, passing these kwargs (``{}`` for the defaults) trains one beside
        the latent, for the planning agent (:class:`~sb3_sc.HierarchicalSC`) to drive
    :param features_kwargs: options of the feature learner: ``"graph"``: ``n_cells``, ``graph_start``,
        ``rebuild_every``, ``min_count``, ``max_transitions``; ``"temporal"``: ``gamma`` (None: the model's),
        ``expectile``, ``random_goal_ratio``, ``tau``, ``goal_dims``; ``"laplacian"``: ``ortho_coef``;
        ``"minpath"``: none (see each encoder's class)
    :param clustering_kwargs: ``"kmeans"``: ``alpha`` (smoothing, Table 1: 0.1), ``reseed_after`` (clusters
        empty in this many consecutive batches move to a batch point; None: never, as the paper's listing);
        ``"kcenters"``: ``refit_every`` (gradient steps between refits), ``n_points`` (latent points per fit)
    """

    policy_aliases: ClassVar[dict[str, type]] = {"MlpPolicy": SCTD3Policy}
    # SB3's TD3 declares these as its TD3Policy and ContinuousCritic, which ours do not derive from
    policy: SCTD3Policy  # type: ignore[assignment]
    critic: ConditionedCritic  # type: ignore[assignment]
    critic_target: ConditionedCritic  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[SCTD3Policy],
        env: GymEnv | str | None,
        dataset: OfflineDataset | None = None,
        n_clusters: int = 100,
        latent_dim: int = 50,
        features: str = "minpath",
        clustering: str | None = "kmeans",
        learning_rate: float | Schedule = 3e-4,
        batch_size: int = 256,
        tau: float = 0.01,
        gamma: float = 0.99,
        mix_ratio: float = 0.5,
        target_policy_noise: float = 0.2,
        target_noise_clip: float = 0.3,
        precision: str = "fp32",
        goal_reacher_kwargs: dict[str, Any] | None = None,
        features_kwargs: dict[str, Any] | None = None,
        clustering_kwargs: dict[str, Any] | None = None,
        online_kwargs: dict[str, Any] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: torch.device | str = "auto",
        _init_setup_model: bool = True,
        **deprecated: Any,
    ) -> None:
        parts = self.check_sc_options(n_clusters, latent_dim, features, clustering, batch_size, mix_ratio,
                                      goal_reacher_kwargs, features_kwargs, clustering_kwargs, policy_kwargs,
                                      deprecated)
        if _init_setup_model and feature_learner(features).needs_dataset and dataset is None:
            raise ValueError(f"features={features!r} learns offline: it draws from a dataset (pass dataset=)")
        super().__init__(policy, env, dataset=dataset, learning_rate=learning_rate, batch_size=batch_size, tau=tau,
                         gamma=gamma, target_policy_noise=target_policy_noise, target_noise_clip=target_noise_clip,
                         precision=precision, online_kwargs=online_kwargs, policy_kwargs=parts["policy_kwargs"],
                         tensorboard_log=tensorboard_log, verbose=verbose, seed=seed, device=device,
                         _init_setup_model=False, **parts["base"])
        self.n_clusters, self.latent_dim = n_clusters, latent_dim
        self.feature_learner, self.clustering, self.mix_ratio = features, clustering, mix_ratio
        self.goal_reacher_kwargs = parts["goal_reacher_kwargs"]
        self.features_kwargs = dict(parts["features_kwargs"] or {})
        self.clustering_kwargs = dict(parts["clustering_kwargs"] or {})
        self._task: torch.Tensor | None = None
        if _init_setup_model:
            self._setup_model()

    @classmethod
    def check_sc_options(cls, n_clusters: int, latent_dim: int, features: str, clustering: str | None,
                         batch_size: int, mix_ratio: float, goal_reacher_kwargs: dict[str, Any] | None,
                         features_kwargs: dict[str, Any] | None, clustering_kwargs: dict[str, Any] | None,
                         policy_kwargs: dict[str, Any] | None, deprecated: dict[str, Any]) -> dict[str, Any]:
        """SCTD3's own options checked, before anything is built, with the deprecated ones in their new places.

        :return: ``goal_reacher_kwargs`` (None: no goal reacher asked for), ``features_kwargs`` and
            ``clustering_kwargs`` as given (upgraded), ``policy_kwargs`` (architecture only), and ``base``: the
            deprecated options for :class:`ConditionedTD3`
        :raises ValueError: naming the option, or the combination, that cannot train
        """
        owner = cls.__name__
        deprecated = dict(deprecated)
        if deprecated.pop("with_goal_reacher", None):
            warnings.warn(f"{owner}(with_goal_reacher=True) is deprecated: pass goal_reacher_kwargs={{}} instead",
                          FutureWarning, stacklevel=3)
            goal_reacher_kwargs = goal_reacher_kwargs if goal_reacher_kwargs is not None else {}
        own = {name: deprecated.pop(name) for name in list(deprecated) if name in SC_CHANGES}
        idle = [name for name in own if getattr(SC_CHANGES[name], "into", None) == "goal_reacher_kwargs"]
        learner = feature_learner(features)  # raises for an unknown name
        if idle and not learner.needs_goal_reacher and goal_reacher_kwargs is None:
            raise ValueError(f"{owner}: {idle[0]} does nothing under features={features!r}, which trains no goal "
                             "reacher (pass goal_reacher_kwargs to train one for the planning agent)")
        policy_kwargs, moved = split_policy_kwargs(owner, policy_kwargs)
        parts = upgrade(owner, own, SC_CHANGES, {"goal_reacher_kwargs": goal_reacher_kwargs,
                                                  "features_kwargs": {**moved, **(features_kwargs or {})},
                                                  "clustering_kwargs": clustering_kwargs})
        if clustering not in CLUSTERING_OPTIONS:
            raise ValueError(f"Unknown clustering {clustering!r}: expected one of {tuple(CLUSTERING_OPTIONS)}")
        for name, value in (("n_clusters", n_clusters), ("latent_dim", latent_dim)):
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if not 0.0 <= mix_ratio <= 1.0:
            raise ValueError(f"mix_ratio must be in [0, 1], got {mix_ratio}")
        check_keys(owner, "features_kwargs", parts["features_kwargs"], feature_options(features),
                   f" for features={features!r}")
        clusters = check_keys(owner, "clustering_kwargs", parts["clustering_kwargs"], CLUSTERING_OPTIONS[clustering],
                              f" for clustering={clustering!r}")
        goal = check_keys(owner, "goal_reacher_kwargs", parts["goal_reacher_kwargs"], GOAL_REACHER_OPTIONS)
        if goal["goal_mix"] is not None:
            check_goal_mix(goal["goal_mix"])
        if goal["n_step"] < 1:
            raise ValueError(f"goal_reacher_kwargs n_step must be >= 1, got {goal['n_step']}")
        if clustering == "kmeans" and batch_size < n_clusters:
            raise ValueError(f"batch_size {batch_size} < n_clusters {n_clusters}: K-Means starts its {n_clusters} "
                             "centres at distinct points of the first batch (raise batch_size or lower n_clusters)")
        if clustering == "kcenters" and clusters["n_points"] < n_clusters:
            raise ValueError(f"clustering_kwargs n_points {clusters['n_points']} < n_clusters {n_clusters}: "
                             "K-Centers picks its centres among them")
        return {**parts, "policy_kwargs": policy_kwargs, "base": deprecated}

    @classmethod
    def check_options(cls, offline: bool = True, **kwargs: Any) -> None:
        """Raise the error that ``SCTD3("MlpPolicy", env, dataset=..., **kwargs)`` would raise for these options,
        without building anything (the command line checks its options before collecting data).

        :param offline: check them as for an offline model (a dataset given)
        """
        for name, kind in NUMBER_OPTIONS.items():  # values typed on a command line arrive as text
            value = kwargs.get(name)
            number = isinstance(value, int if kind is int else (int, float)) and not isinstance(value, bool)
            if name in kwargs and not number and not (name == "learning_rate" and callable(value)):
                raise ValueError(f"{name} must be {'a whole number' if kind is int else 'a number'}, got {value!r}")
        bound = inspect.signature(cls.__init__).bind(None, "MlpPolicy", None, **kwargs)
        bound.apply_defaults()
        args = bound.arguments
        try:  # an option that never existed is a TypeError in Python, a usage error here like the others
            parts = cls.check_sc_options(args["n_clusters"], args["latent_dim"], args["features"], args["clustering"],
                                         args["batch_size"], args["mix_ratio"], args["goal_reacher_kwargs"],
                                         args["features_kwargs"], args["clustering_kwargs"], args["policy_kwargs"],
                                         args["deprecated"])
            options = upgrade(cls.__name__, parts["base"], BASE_CHANGES, {"online_kwargs": args["online_kwargs"]})
        except TypeError as e:
            raise ValueError(str(e)) from e
        cls.check_base_options(cls.__name__, offline, args["batch_size"], args["tau"], args["gamma"], args["precision"],
                               options["online_kwargs"])

    def _upgrade_saved_options(self) -> None:
        with_goal_reacher = self.__dict__.pop("with_goal_reacher", None)
        saved = {name: self.__dict__.pop(name) for name in list(self.__dict__) if name in SC_CHANGES}
        if not saved and with_goal_reacher is None:
            return
        trained_reacher = feature_learner(self.feature_learner).needs_goal_reacher or bool(with_goal_reacher)
        def applies(name: str) -> bool:  # a saved option this model's variant reads (0.1 saved them all)
            change = SC_CHANGES[name]
            if not isinstance(change, Moved):
                return True  # a removed option: checked against its neutral value
            if change.into == "clustering_kwargs":
                return change.key in CLUSTERING_OPTIONS[self.clustering]
            return trained_reacher  # goal_reacher_kwargs

        saved = {name: value for name, value in saved.items() if applies(name)}
        saved["experimental"] = saved.get("experimental") or {}
        policy_kwargs, moved = split_policy_kwargs(type(self).__name__, self.policy_kwargs, warn=False)
        parts = upgrade(type(self).__name__, saved, SC_CHANGES,
                        {"goal_reacher_kwargs": {} if trained_reacher else None, "features_kwargs": moved,
                         "clustering_kwargs": {}}, saved=True)
        self.policy_kwargs = policy_kwargs
        self.goal_reacher_kwargs = parts["goal_reacher_kwargs"]
        self.features_kwargs = dict(parts["features_kwargs"] or {})
        self.clustering_kwargs = dict(parts["clustering_kwargs"] or {})

    # --- ConditionedTD3 hooks --------------------------------------------------------------

    def _condition_dim(self) -> int:
        return self.n_clusters if self.clustering else self.latent_dim

    def _goal_reacher_options(self) -> dict[str, Any] | None:
        """The goal reacher's arguments (:class:`~sb3_sc.goal.GoalReacher`), None when the model trains none."""
        if not self._trains_goal_reacher():
            return None
        goal = {**GOAL_REACHER_OPTIONS, **(self.goal_reacher_kwargs or {})}
        goal_mix = goal["goal_mix"] or default_goal_mix(self._offline())
        return {"gamma": goal["gamma"] or self.gamma, "goal_mix": tuple(goal_mix), "n_step": goal["n_step"],
                "tau": self.tau, "target_policy_noise": self.target_policy_noise,
                "target_noise_clip": self.target_noise_clip}

    def _clustering_options(self) -> dict[str, Any]:
        """``clustering_kwargs`` completed with the clustering's defaults."""
        return {**CLUSTERING_OPTIONS[self.clustering], **self.clustering_kwargs}

    def _usfa_options(self) -> dict[str, Any]:
        """The USFA's arguments beside its sizes (:class:`~sb3_sc.sctd3.usfa.USFA`)."""
        return {"tau": self.tau, "target_policy_noise": self.target_policy_noise,
                "target_noise_clip": self.target_noise_clip}

    def _policy_kwargs(self) -> dict[str, Any]:
        clusterer = self._clustering_options() if self.clustering == "kmeans" else {}
        return {"obs_dim": self.obs_dim, "features": self.feature_learner, "clustering": self.clustering,
                "n_clusters": self.n_clusters, "latent_dim": self.latent_dim, "gamma": self.gamma,
                "goal_reacher_kwargs": self._goal_reacher_options(), "features_kwargs": self.features_kwargs,
                "clustering_kwargs": clusterer, "usfa_kwargs": self._usfa_options()}

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        names = ["policy", "actor.optimizer", "critic.optimizer", "policy.encoder.optimizer"]
        if self.policy.goal_reacher is not None:
            names += ["policy.goal_reacher.actor.optimizer", "policy.goal_reacher.critic.optimizer"]
        return names, []

    def _trains_goal_reacher(self) -> bool:
        """Whether the model trains a goal reacher: always for the feature learners fed by one, else when
        ``goal_reacher_kwargs`` asks for one."""
        return feature_learner(self.feature_learner).needs_goal_reacher or self.goal_reacher_kwargs is not None

    def _n_step(self) -> int:
        goal = self._goal_reacher_options()
        return 1 if goal is None else goal["n_step"]

    def _offline_options(self) -> list[str]:
        goal = self._goal_reacher_options()
        future = goal is not None and goal["goal_mix"][1] > 0
        return [*super()._offline_options(), *(["future-state goals (goal_mix[1] > 0)"] if future else [])]

    def _exploration_condition(self, n: int) -> np.ndarray:
        w = normalize_task(torch.randn(n, self._condition_dim()), center=self.clustering is not None)
        return w.numpy()

    # --- training (Algorithm 1) ------------------------------------------------------------

    def _phases(self) -> tuple[bool, bool, bool, bool]:
        """Which of (goal reacher, encoder, clusters, USFA) train at this gradient step: all four, as the paper's
        benchmarks (a study may schedule them otherwise)."""
        return True, True, True, True

    def _gradient_step(self, batch: TransitionBatch) -> dict[str, torch.Tensor]:
        policy = self.policy
        train_goal, train_encoder, train_clusters, train_usfa = self._phases()
        logs: dict[str, torch.Tensor] = {}
        if train_goal and policy.goal_reacher is not None:  # line 4
            logs.update(policy.goal_reacher.train_step(batch, self._actor_due()))
        if train_encoder:  # line 5: Eq. (9), or the chosen feature learner's loss
            logs.update(policy.encoder.train_step(batch, FeatureContext(policy.goal_reacher, self.sampler)))
        if train_clusters or (policy.clusterer is not None and not bool(policy.clusterer.fitted)):  # line 6
            self._update_clusters(batch)
        if train_usfa:  # line 7
            logs.update(self._usfa_step(batch))
        return logs

    @torch.no_grad()
    def _update_clusters(self, batch: TransitionBatch) -> None:
        clusterer = self.policy.clusterer
        if isinstance(clusterer, OnlineKMeans):
            clusterer.partial_fit(self.policy.encoder(batch.observations).float())
        elif isinstance(clusterer, KCenters) and (not bool(clusterer.fitted) or
                                                  self._n_updates % self._clustering_options()["refit_every"] == 0):
            points = batch.observations
            if self.sampler is not None:
                points = self.sampler.observations(self.sampler.sample_indices(self._clustering_options()["n_points"]))
            clusterer.fit(self.policy.encoder(points).float())

    def _usfa_step(self, batch: TransitionBatch) -> dict[str, torch.Tensor]:
        """Line 7: the USFA's TD3 step on training tasks w (Section 4.3) and reward features phi(s')
        (ExORL's relabelling: the reward of a transition is that of the state it reaches)."""
        policy = self.policy
        with torch.no_grad():
            next_features = policy.reward_features(batch.next_observations)
            n = len(next_features)
            states = next_features[torch.randperm(n, device=next_features.device)]  # random dataset states' phi
            tasks = sample_tasks(n, states, self.mix_ratio, center=policy.clustered)
        return policy.usfa.train_step(batch, tasks, next_features, self._actor_due())

    def _record_logs(self) -> None:
        """Also the clusters' statistics on a fixed spread of 4,096 dataset states: no random draw, so that
        logging never moves training's random stream (``log_interval``, or ``learn`` called in segments, trains
        the same model)."""
        super()._record_logs()
        clusterer = self.policy.clusterer
        if clusterer is not None and bool(clusterer.fitted) and self.sampler is not None:
            with torch.no_grad():
                n = len(self.sampler)
                k = min(CLUSTER_STATS_STATES, n)  # whole numbers: a float spread rounds past n - 1 from n = 2^24
                spread = torch.arange(k, device=self.sampler.device) * (n - 1) // max(k - 1, 1)
                points = self.sampler.observations(spread)
                for key, value in clusterer.stats(self.policy.encoder(points)).items():
                    self.logger.record(f"train/{key}", float(value))

    # --- zero-shot surface -----------------------------------------------------------------

    @torch.no_grad()
    def infer_task(self, next_observations: np.ndarray, rewards: np.ndarray, normalize: bool = True) -> np.ndarray:
        """The task w whose reward phi(s') . w best fits the samples (r_i of s'_i) (Section 4.3).

        SC: w_i = mean reward of the samples in cluster i (Eq. 10). A cluster with no sample gets
        the mean of the other clusters' means, i.e. 0 after centring: no preference either way.
        SF: least squares w = argmin ||phi(S') w - r||^2 (no regularisation, as controllable_agent).
        Then, with ``normalize``, w is projected on the sqrt(d) sphere (centred first for SC).

        :return: (d,) float32
        """
        _, w = self._fit_task(next_observations, rewards)
        if normalize:
            w = normalize_task(w, center=self.policy.clustered)
        return w.cpu().numpy()

    def _fit_task(self, next_observations: np.ndarray, rewards: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """phi(s') of the samples and the unnormalised w of :meth:`infer_task` (Eq. 10 for SC)."""
        next_obs = self.as_states(next_observations)
        r = self._to_tensor(rewards).reshape(-1)
        if len(r) != len(next_obs):
            raise ValueError(f"{len(next_obs)} observations but {len(r)} rewards")
        phi = self.policy.reward_features(next_obs)
        if self.policy.clustered:
            return phi, cluster_mean_task(phi.sum(0), (phi * r[:, None]).sum(0))
        # float64 SVD on the CPU (gelsd, numpy's driver): torch's default CPU driver (gelsy) returns another w from one
        # call to the next on the same ill-conditioned features, a latent's usual condition
        solution = torch.linalg.lstsq(phi.cpu().double(), r.cpu().double()[:, None], driver="gelsd").solution
        return phi, solution[:, 0].to(phi.device, phi.dtype)

    def reward_fit(self, next_observations: np.ndarray, rewards: np.ndarray) -> float:
        """R^2 of Eq. (10)'s fit phi(s') . w of reward samples (w unnormalised): the share of the reward's variance
        that the features express, a hint of why an agent fails on a task. A dense reward fitted poorly (e.g. a
        speed, where clusters hold configurations) is one the clusters cannot tell apart; a sparse one may fit
        as poorly and still be pursued, its rare states enough to rank their cluster first
        (``results/foreign_envs/``). 1.0 for a constant reward."""
        r = np.asarray(rewards, np.float64).reshape(-1)
        with torch.no_grad():
            phi, w = self._fit_task(next_observations, rewards)
            fitted = (phi @ w).cpu().numpy()
        total = float(((r - r.mean()) ** 2).sum())
        return 1.0 - float(((r - fitted) ** 2).sum()) / total if total > 0 else 1.0

    @torch.no_grad()
    def successor_clusters(self, observations: np.ndarray, task: np.ndarray | None = None,
                           actions: np.ndarray | None = None) -> np.ndarray:
        """psi(s, pi(s; w); w) (n, d): expected discounted time in each cluster (mean of the twins).

        For SC every row is >= 0 and sums to 1/(1 - gamma). ``task``: one w for every observation, or one per
        observation (n, d). With ``actions`` (n, action_dim), psi(s, a; w) of those actions instead, then
        following pi: what each of several candidate actions is worth on a task is
        ``successor_clusters(states, task, actions) @ w``.
        """
        obs = self.as_states(observations)
        sw = torch.cat([obs, self._task_tensor(len(obs), task)], -1)
        if actions is None:
            chosen = self.actor(sw)
        else:
            chosen = self._to_tensor(actions)
            action_dim = self.action_space.shape[0]
            if chosen.shape[-1] != action_dim or chosen.numel() != len(obs) * action_dim:
                raise ValueError(f"actions have shape {tuple(chosen.shape)}: expected one action of dim {action_dim} "
                                 f"per observation ({len(obs)})")
            chosen = chosen.reshape(len(obs), action_dim)
        return self.policy.successor(sw, chosen).mean(0).cpu().numpy()

    @property
    def clustered(self) -> bool:
        """Whether the reward features are clusters (SC), not the latent itself (SF)."""
        return self.clustering is not None

    @torch.no_grad()
    def features(self, observations: np.ndarray) -> np.ndarray:
        """phi(s) (n, d): one-hot clusters (SC) or the latent (SF)."""
        return self.policy.reward_features(self.as_states(observations)).cpu().numpy()

    @torch.no_grad()
    def latent(self, observations: np.ndarray) -> np.ndarray:
        """varphi(s) (n, latent_dim): the encoder output."""
        return self.policy.encoder(self.as_states(observations)).cpu().numpy()

    @torch.no_grad()
    def cluster(self, observations: np.ndarray) -> np.ndarray:
        """(n,) cluster id of each state (clustered models only)."""
        if self.policy.clusterer is None:
            raise ValueError("cluster() needs a clustered model (clustering='kmeans' or 'kcenters')")
        return self.policy.clusterer.predict(self.policy.encoder(
            self.as_states(observations))).cpu().numpy()

    def distance(self, observations: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Minimal-path distance estimate in steps: the latent's own where it measures steps
        (``features="temporal"``), else Eq. (5) from the goal reacher."""
        if self.policy.encoder.measures_steps:
            with torch.no_grad():
                return self.policy.encoder.steps(self.as_states(observations), self.as_states(goals)).cpu().numpy()
        if self.policy.goal_reacher is None:
            raise ValueError("distance() needs a goal reacher (features='minpath' or 'graph') or "
                             "features='temporal'")
        return self._minpath_distance(self.policy.goal_reacher, observations, goals)

    def task_from_occupancy(self, observation: np.ndarray, desired_visits: np.ndarray, steps: int = 300,
                            lr: float = 0.05) -> np.ndarray:
        """The task whose Successor Clusters at ``observation`` best match ``desired_visits`` (Eq. 11).

        Gradient descent on w = normalize_task(v) of ||psi(s0, pi(s0; w); w) - O(s0)||^2, so that w stays
        where the training tasks lie: on the sqrt(d) sphere and, for SC, centred (as :meth:`infer_task`'s:
        adding a constant to w adds a constant to every Q, and the USFA only ever saw centred tasks).
        ``desired_visits`` is rescaled to sum to 1/(1 - gamma).
        """
        s0 = self.as_states(observation)
        target = self._to_tensor(desired_visits).reshape(1, self.task_dim)
        if self.policy.clustered:
            target = target / target.sum().clamp_min(1e-8) / (1.0 - self.gamma)
        start = self._task if self._task is not None else target[0] - target.mean()
        v = start.clone().reshape(1, -1).requires_grad_(True)
        optimizer = torch.optim.Adam([v], lr=lr)
        for _ in range(steps):
            w = normalize_task(v, center=self.policy.clustered)
            sw = torch.cat([s0, w], -1)
            loss = (self.policy.successor(sw, self.actor(sw)).mean(0) - target).pow(2).sum()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
        self.policy.zero_grad(set_to_none=True)
        return normalize_task(v.detach(), center=self.policy.clustered)[0].cpu().numpy()

    def explain(self, observation: np.ndarray, task: np.ndarray | None = None, top: int = 5) -> Explanation:
        """The ``top`` clusters where the agent at ``observation`` expects to spend most discounted time,
        psi(s, pi(s; w); w) (Eq. 6), each with that time and its centre as a state (the dataset state
        nearest the cluster's centre in the latent); ``print`` it for a table.

        :param task: w (default: the task of :meth:`set_task`)
        """
        return explain(self, observation, task, top)
