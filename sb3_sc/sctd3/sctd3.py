"""SCTD3: Successor Clusters learned offline with TD3 (Algorithm 1), acting zero-shot on any reward."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch
from stable_baselines3.common.type_aliases import GymEnv

from sb3_sc.common.conditioned import TaskConditionedTD3
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.networks import ConditionedCritic
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.common.tasks import cluster_mean_task, normalize_task, sample_tasks
from sb3_sc.features.clustering import KCenters, OnlineKMeans
from sb3_sc.features.encoders import GraphEncoder, TemporalEncoder
from sb3_sc.sctd3.explain import Explanation, explain
from sb3_sc.sctd3.policies import SCTD3Policy, trains_goal_reacher

EXPERIMENTAL = ("phase_steps",)


class SCTD3(TaskConditionedTD3):
    """Successor Clusters (SCs) with a TD3 actor, or successor features (SFs) when ``clustering=None``.

    ``features`` x ``clustering`` gives the paper's variants: SC+Minpath (default), SC+Laplacian
    (``features="laplacian"``), SF+Minpath and SF+Laplacian (``clustering=None``); ``features="graph"``
    fits the latent of Eq. (9) to route lengths through the data's graph of cells instead of the goal
    reacher's distances (:class:`~sb3_sc.features.GraphEncoder`); ``features="temporal"`` learns it
    as an offline temporal distance by expectile regression, with no goal reacher
    (:class:`~sb3_sc.features.TemporalEncoder`, HILP's phi).

    :param dataset: reward-free :class:`OfflineDataset`; ``learn()`` is then offline
    :param n_clusters: d, the number of clusters (= task dim for SC)
    :param latent_dim: n, the latent dim (= task dim for SF)
    :param features: ``"minpath"``, ``"graph"``, ``"temporal"`` or ``"laplacian"`` (``"graph"`` and
        ``"temporal"`` learn offline only)
    :param clustering: ``"kmeans"`` (online non-stationary), ``"kcenters"`` (farthest-first) or None
    :param mix_ratio: share of training tasks taken from the features of random dataset states
    :param goal_gamma: discount of the goal reacher (None: ``gamma``); its horizon bounds the distances it can measure
    :param goal_mix: goal reacher hindsight mix (s', future state, random state)
    :param goal_n_step: steps of the goal reacher's TD targets (1: the paper's; see :class:`~sb3_sc.goal.GoalReacher`)
    :param goal_max_steps: the goal reacher's distances (Eq. 5) are capped at this many steps; past a few horizons
        1/(1 - goal_gamma) its Q is near saturation and the step count mostly noise
    :param kmeans_alpha: smoothing of the online K-Means (Table 1: 0.1)
    :param kmeans_reseed_after: K-Means clusters empty in this many consecutive batches are reseeded
        at a batch point (None: never, as the paper's listing)
    :param kcenters_interval: K-Centers refit period (gradient steps) while features are learned
    :param kcenters_points: latent points per K-Centers fit
    :param with_goal_reacher: train a goal reacher with a latent learned without one (``"temporal"``,
        ``"laplacian"``), for the planning agent (:class:`~sb3_sc.HierarchicalSC`) to drive; None: only where
        the features need one (``"minpath"``, ``"graph"``)
    :param feature_steps: after this many steps the goal reacher, encoder and clusters freeze (None: never)
    :param bc_alpha: the USFA's actor by TD3+BC (Fujimoto & Gu, 2021): -alpha Q / mean|Q| + ||pi(s; w) - a||^2
        keeps it near the dataset's actions, where psi is fitted (2.5 is theirs); None: plain TD3, as the paper
    :param experimental: options for studies, measured to give nothing on the maze
        (results/zero_shot_maze_variants.md). One so far: ``{"phase_steps": (g, e, c)}``, the sequential
        schedule: the goal reacher alone for g gradient steps, then the encoder for e, the clusters for c,
        then the USFA (a latent's quality can be measured after g + e steps; ``feature_steps`` then
        does nothing and is refused)

    Every gradient step runs Algorithm 1's lines 4-7 in turn: the goal reacher's TD3 step, the
    encoder's, the clusters' update and the USFA's TD3 step (:class:`~sb3_sc.sctd3.usfa.USFA`).
    ``schedule``, ``hindsight_ratio``, ``usfa_n_step`` and ``psi_loss`` were removed (measured to give
    nothing on the maze; the table keeps the commit that measured them); a model saved with one of
    them set fails to load, naming it.
    """

    removed_options: ClassVar[dict[str, tuple[Any, str]]] = {
        "schedule": ("joint", "the sequential schedule is experimental={'phase_steps': (g, e, c)}"),
        "phase_steps": (None, "pass experimental={'phase_steps': (g, e, c)}"),
        "hindsight_ratio": (0.0, "measured to give nothing on the maze"),
        "usfa_n_step": (1, "measured to give nothing on the maze"),
        "psi_loss": ("mse", "measured to give nothing on the maze"),
    }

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
        n_clusters: int = 50,
        latent_dim: int = 50,
        features: str = "minpath",
        clustering: str | None = "kmeans",
        mix_ratio: float = 0.5,
        goal_gamma: float | None = None,
        goal_mix: tuple[float, float, float] = (0.5, 0.0, 0.5),
        goal_n_step: int = 1,
        goal_max_steps: int = 1000,
        kmeans_alpha: float = 0.1,
        kmeans_reseed_after: int | None = 100,
        kcenters_interval: int = 1_000,
        kcenters_points: int = 10_000,
        with_goal_reacher: bool | None = None,
        feature_steps: int | None = None,
        bc_alpha: float | None = None,
        experimental: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        removed = sorted(set(kwargs) & set(self.removed_options))
        if removed:
            raise ValueError(f"SCTD3 no longer has {removed[0]}: {self.removed_options[removed[0]][1]}")
        experimental = dict(experimental or {})
        unknown = set(experimental) - set(EXPERIMENTAL)
        if unknown:
            raise ValueError(f"Unknown experimental option {sorted(unknown)[0]!r}: expected one of {EXPERIMENTAL}")
        if "phase_steps" in experimental:
            phases = experimental["phase_steps"] = tuple(experimental["phase_steps"])
            if len(phases) != 3 or min(phases) < 0:
                raise ValueError(f"experimental phase_steps must be 3 non-negative step counts, got {phases}")
            if feature_steps is not None:
                raise ValueError("feature_steps does nothing under the experimental phase_steps (the phases "
                                 "decide what trains): pass one of them")
        init = kwargs.pop("_init_setup_model", True)
        if init and features == "graph" and dataset is None:
            raise ValueError("features='graph' learns offline: its graph is drawn from a dataset (pass dataset=)")
        if init and features == "temporal" and dataset is None:
            raise ValueError("features='temporal' learns offline: its goals are future states of the dataset's "
                             "trajectories (pass dataset=)")
        super().__init__(policy, env, dataset=dataset, _init_setup_model=False, **kwargs)
        self.n_clusters, self.latent_dim = n_clusters, latent_dim
        self.feature_learner, self.clustering = features, clustering
        self.mix_ratio = mix_ratio
        self.goal_gamma, self.goal_mix, self.kmeans_alpha = goal_gamma, tuple(goal_mix), kmeans_alpha
        self.goal_n_step, self.goal_max_steps = goal_n_step, goal_max_steps
        self.kmeans_reseed_after = kmeans_reseed_after
        self.kcenters_interval, self.kcenters_points = kcenters_interval, kcenters_points
        self.with_goal_reacher = with_goal_reacher
        self.feature_steps, self.experimental, self.bc_alpha = feature_steps, experimental, bc_alpha
        self._task: torch.Tensor | None = None
        if init:
            self._setup_model()

    # --- ConditionedTD3 hooks --------------------------------------------------------------

    def _condition_dim(self) -> int:
        return self.n_clusters if self.clustering else self.latent_dim

    def _policy_kwargs(self) -> dict[str, Any]:
        goal_kwargs = {"gamma": self.goal_gamma or self.gamma, "goal_mix": self.goal_mix, "tau": self.tau,
                       "n_step": self.goal_n_step, "max_steps": self.goal_max_steps,
                       "target_policy_noise": self.target_policy_noise, "target_noise_clip": self.target_noise_clip}
        return {"obs_dim": self.obs_dim, "features": self.feature_learner, "clustering": self.clustering,
                "n_clusters": self.n_clusters, "latent_dim": self.latent_dim, "gamma": self.gamma,
                "kmeans_alpha": self.kmeans_alpha, "kmeans_reseed_after": self.kmeans_reseed_after,
                "with_goal_reacher": self.with_goal_reacher, "goal_kwargs": goal_kwargs,
                "usfa_kwargs": {"tau": self.tau, "target_policy_noise": self.target_policy_noise,
                                "target_noise_clip": self.target_noise_clip, "bc_alpha": self.bc_alpha}}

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
        return trains_goal_reacher(self.feature_learner, self.with_goal_reacher)

    def _n_step(self) -> int:
        return self.goal_n_step if self._trains_goal_reacher() else 1

    def _offline_options(self) -> list[str]:
        future = self._trains_goal_reacher() and self.goal_mix[1] > 0  # a goal reacher's
        return [*super()._offline_options(), *(["future-state goals (goal_mix[1] > 0)"] if future else [])]

    def _exploration_condition(self, n: int) -> np.ndarray:
        w = normalize_task(torch.randn(n, self._condition_dim()), center=self.clustering is not None)
        return w.numpy()

    # --- training (Algorithm 1) ------------------------------------------------------------

    def _phases(self) -> tuple[bool, bool, bool, bool]:
        """Which of (goal reacher, encoder, clusters, USFA) train at this gradient step: all of them (the
        first three until ``feature_steps``), or under the experimental ``phase_steps`` one after the other."""
        n = self._n_updates
        if "phase_steps" not in self.experimental:
            learning = self.feature_steps is None or n < self.feature_steps
            return learning, learning, learning, True
        g, e, c = self.experimental["phase_steps"]
        if self.policy.goal_reacher is None:
            g = 0
        return n < g, g <= n < g + e, g + e <= n < g + e + c, n >= g + e + c

    def _gradient_step(self, batch: TransitionBatch) -> dict[str, torch.Tensor]:
        policy = self.policy
        train_goal, train_encoder, train_clusters, train_usfa = self._phases()
        logs: dict[str, torch.Tensor] = {}
        if train_goal and policy.goal_reacher is not None:  # line 4
            logs.update(policy.goal_reacher.train_step(batch, self._actor_due()))
        if train_encoder:  # line 5: Eq. (9) or the Laplacian loss
            if isinstance(policy.encoder, GraphEncoder) and policy.encoder.rebuild_due():
                assert self.sampler is not None and policy.goal_reacher is not None  # offline: see __init__
                policy.encoder.rebuild(self.sampler, policy.goal_reacher)
            logs.update(policy.encoder.train_step(batch, policy.goal_reacher))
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
                                                  self._n_updates % self.kcenters_interval == 0):
            points = batch.observations
            if self.sampler is not None:
                points = self.sampler.observations(self.sampler.sample_indices(self.kcenters_points))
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
        super()._record_logs()
        clusterer = self.policy.clusterer
        if clusterer is not None and bool(clusterer.fitted) and self.sampler is not None:
            with torch.no_grad():
                points = self.sampler.observations(self.sampler.sample_indices(4096))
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
        next_obs = self._states(next_observations)
        r = self._to_tensor(rewards).reshape(-1)
        if len(r) != len(next_obs):
            raise ValueError(f"{len(next_obs)} observations but {len(r)} rewards")
        phi = self.policy.reward_features(next_obs)
        if self.policy.clustered:
            w = cluster_mean_task(phi.sum(0), (phi * r[:, None]).sum(0))
        else:
            w = torch.linalg.lstsq(phi, r[:, None]).solution[:, 0]
        if normalize:
            w = normalize_task(w, center=self.policy.clustered)
        return w.cpu().numpy()

    @torch.no_grad()
    def successor_clusters(self, observations: np.ndarray, task: np.ndarray | None = None) -> np.ndarray:
        """psi(s, pi(s; w); w) (n, d): expected discounted time in each cluster (mean of the twins).

        For SC every row is >= 0 and sums to 1/(1 - gamma).
        """
        obs = self._states(observations)
        sw = torch.cat([obs, self._task_tensor(len(obs), task)], -1)
        return self.policy.successor(sw, self.actor(sw)).mean(0).cpu().numpy()

    @torch.no_grad()
    def features(self, observations: np.ndarray) -> np.ndarray:
        """phi(s) (n, d): one-hot clusters (SC) or the latent (SF)."""
        return self.policy.reward_features(self._states(observations)).cpu().numpy()

    @torch.no_grad()
    def latent(self, observations: np.ndarray) -> np.ndarray:
        """varphi(s) (n, latent_dim): the encoder output."""
        return self.policy.encoder(self._states(observations)).cpu().numpy()

    @torch.no_grad()
    def cluster(self, observations: np.ndarray) -> np.ndarray:
        """(n,) cluster id of each state (clustered models only)."""
        if self.policy.clusterer is None:
            raise ValueError("cluster() needs a clustered model (clustering='kmeans' or 'kcenters')")
        return self.policy.clusterer.predict(self.policy.encoder(
            self._states(observations))).cpu().numpy()

    def distance(self, observations: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Minimal-path distance estimate in steps: Eq. (5) from the goal reacher (``features="minpath"`` or
        ``"graph"``), or the temporal latent's distance read as steps (``features="temporal"``)."""
        if isinstance(self.policy.encoder, TemporalEncoder):
            return self.policy.encoder.steps(self._states(observations), self._states(goals)).cpu().numpy()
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
        s0 = self._states(observation)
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
