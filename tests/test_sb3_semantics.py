"""SB3's names mean what they mean in SB3's TD3: refused offline where they cannot apply, honoured otherwise."""

import csv
import inspect
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure

from sb3_sc import FBTD3, SCTD3, GoalTD3
from sb3_sc.common.conditioned import ConditionedTD3
from sb3_sc.sctd3.sctd3 import SC_CHANGES

TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
MAZE = "SC/point_mass_maze-v0"


def tiny(data, **kwargs):
    kwargs.setdefault("policy_kwargs", TINY)
    kwargs.setdefault("seed", 0)
    return SCTD3("MlpPolicy", gym.make(MAZE), dataset=data, n_clusters=6, latent_dim=4, batch_size=32, **kwargs)


class EveryStep(BaseCallback):
    """Keeps each gradient step's logged values and every optimiser's learning rate."""

    def __init__(self) -> None:
        super().__init__()
        self.logs: list[dict[str, float]] = []
        self.lrs: list[list[float]] = []

    def _on_step(self) -> bool:
        self.logs.append({k: float(v) for k, v in self.model._last_logs.items()})
        self.lrs.append([opt.param_groups[0]["lr"] for opt, _ in self.model.policy.optimizers()])
        return True


@pytest.mark.parametrize("name", ["buffer_size", "learning_starts", "train_freq", "gradient_steps"])
def test_offline_refuses_what_cannot_apply(maze_dataset, name):
    with pytest.raises(ValueError, match=rf"online_kwargs \({name}\) do not apply offline"):
        tiny(maze_dataset, online_kwargs={name: 10})


def test_online_honours_buffer_size_and_learning_starts():
    model = SCTD3("MlpPolicy", MAZE, n_clusters=6, latent_dim=4, batch_size=16, seed=0, policy_kwargs=TINY,
                  online_kwargs={"buffer_size": 300, "learning_starts": 40})
    model.learn(60)
    assert model.replay_buffer.buffer_size == 300 and model._n_updates == 60 - 40


def test_future_goals_and_n_step_need_a_dataset():
    """Online batches carry no later states: future-state goals and n-step targets are refused, and the
    default hindsight mix online is the paper's, which needs none."""
    with pytest.raises(ValueError, match=r"future-state goals \(goal_mix\[1\] > 0\) need a dataset"):
        SCTD3("MlpPolicy", MAZE, goal_reacher_kwargs={"goal_mix": (0.2, 0.5, 0.3)}, policy_kwargs=TINY)
    with pytest.raises(ValueError, match="future-state goals"):
        GoalTD3("MlpPolicy", MAZE, goal_mix=(0.2, 0.5, 0.3))
    with pytest.raises(ValueError, match="n-step targets"):
        SCTD3("MlpPolicy", MAZE, goal_reacher_kwargs={"n_step": 3}, policy_kwargs=TINY)
    assert SCTD3("MlpPolicy", MAZE, policy_kwargs=TINY).policy.goal_reacher.goal_mix == (0.5, 0.0, 0.5)
    assert GoalTD3("MlpPolicy", MAZE).goal_mix == (0.5, 0.0, 0.5)


@pytest.mark.parametrize("algo", ["sctd3", "goaltd3", "fbtd3"])
def test_policy_delay(maze_dataset, algo):
    """policy_delay=2 (deprecated, honoured for a release): the critics step every gradient step, the actors (and
    the targets) every second one, and the actor losses are logged on those steps only, as SB3's TD3 does."""
    with pytest.warns(FutureWarning, match=r"policy_delay=...\) is deprecated"):
        if algo == "sctd3":
            model = tiny(maze_dataset, policy_delay=2)
        elif algo == "goaltd3":
            model = GoalTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, batch_size=32, seed=0, policy_delay=2,
                            policy_kwargs={"hidden_dim": 32, "branch_dim": 16})
        else:
            model = FBTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, z_dim=4, batch_size=32, seed=0,
                          policy_delay=2, policy_kwargs={"hidden_dim": 32, "branch_dim": 16,
                                                         "backward_hidden_dim": 32})
    target_before = [p.clone() for p in model.policy.parameters() if not p.requires_grad]
    steps = EveryStep()
    model.learn(6, callback=steps)
    actors = [m for m in model.policy.modules() if type(m).__name__ == "ConditionedActor"]
    for actor in actors:
        assert int(next(iter(actor.optimizer.state.values()))["step"]) == 3
    critics = [m.optimizer for m in model.policy.modules() if hasattr(m, "optimizer") and m not in actors]
    assert all(int(next(iter(opt.state.values()))["step"]) == 6 for opt in critics)
    actor_keys = [k for k in steps.logs[-1] if k.endswith("actor_loss")]
    assert actor_keys
    for step, logs in enumerate(model_logs_by_step(steps, actor_keys), start=1):
        assert logs == (step % 2 == 0), step
    assert any(not torch.equal(a, b) for a, b in
               zip(target_before, [p for p in model.policy.parameters() if not p.requires_grad], strict=True))
    with pytest.raises(ValueError, match="policy_delay must be >= 1"), pytest.warns(FutureWarning):
        tiny(maze_dataset, policy_delay=0)


def model_logs_by_step(steps: EveryStep, keys: list[str]) -> list[bool]:
    """Whether each step logged a new value for ``keys`` (``_last_logs`` keeps the last one)."""
    seen, previous = [], None
    for logs in steps.logs:
        current = tuple(logs.get(k) for k in keys)
        seen.append(current != previous and None not in current)
        previous = current
    return seen


def test_learning_rate_schedule_reaches_every_optimiser(maze_dataset):
    """SB3's progress offline: at gradient step k of n, every optimiser runs at schedule(1 - k/n) times
    its coefficient (the encoder's feature_lr_coef)."""
    def schedule(progress: float) -> float:
        return 1e-4 + 1e-3 * progress

    model = tiny(maze_dataset, learning_rate=schedule)
    steps = EveryStep()
    model.learn(8, callback=steps)
    coefs = [coef for _, coef in model.policy.optimizers()]
    assert len(coefs) == 5 and coefs.count(5.0) == 1  # actor, psi, encoder, the goal reacher's actor and critic
    for k, lrs in enumerate(steps.lrs, start=1):
        np.testing.assert_allclose(lrs, [schedule(1 - k / 8) * c for c in coefs], rtol=1e-12)


def test_logged_losses_are_means_since_the_last_dump(maze_dataset, tmp_path):
    model = tiny(maze_dataset)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    steps = EveryStep()
    model.learn(8, callback=steps, log_interval=4)
    with open(tmp_path / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    for row, logged in zip(rows, (steps.logs[:4], steps.logs[4:]), strict=True):
        for key in ("psi_loss", "actor_loss", "goal_q_loss", "latent_loss"):
            assert float(row[f"train/{key}"]) == pytest.approx(np.mean([s[key] for s in logged]), rel=1e-6)
        assert float(row["train/learning_rate"]) == pytest.approx(3e-4)  # the default


def test_policy_kwargs_net_arch_and_optimizer(maze_dataset, tmp_path):
    kwargs = {**TINY, "net_arch": {"pi": [8, 8], "qf": [12]}, "optimizer_class": torch.optim.SGD,
              "optimizer_kwargs": {"momentum": 0.5}}
    model = tiny(maze_dataset, policy_kwargs=kwargs)
    actor_widths = [m.out_features for m in model.actor.head if isinstance(m, torch.nn.Linear)]
    assert actor_widths == [8, 8, 2] and model.policy.goal_reacher.actor.head[2].out_features == 8
    assert model.critic.hidden.weight.shape == (2, 32, 12) and len(model.critic.deeper) == 0
    optimizers = [opt for opt, _ in model.policy.optimizers()]
    assert all(type(opt) is torch.optim.SGD and opt.defaults["momentum"] == 0.5 for opt in optimizers)
    model.learn(5)
    model.save(tmp_path / "model")
    loaded = SCTD3.load(tmp_path / "model", dataset=maze_dataset)
    assert all(type(opt) is torch.optim.SGD for opt, _ in loaded.policy.optimizers())
    obs = maze_dataset.observations[:10]
    np.testing.assert_array_equal(loaded.successor_clusters(obs, task=np.ones(6)), model.successor_clusters(
        obs, task=np.ones(6)))
    default = tiny(maze_dataset)
    assert all(type(opt) is torch.optim.Adam and opt.defaults["fused"] for opt, _ in default.policy.optimizers())
    with pytest.raises(ValueError, match="net_arch keys must be 'pi' and 'qf'"):
        tiny(maze_dataset, policy_kwargs={**TINY, "net_arch": {"vf": [8]}})
    with pytest.raises(ValueError, match="at least one positive hidden width"):
        tiny(maze_dataset, policy_kwargs={**TINY, "net_arch": []})


@pytest.mark.parametrize(("name", "value"), [("psi_loss", "kl"), ("hindsight_ratio", 1.0), ("usfa_n_step", 5),
                                             ("schedule", "sequential"), ("bc_alpha", 2.5), ("feature_steps", 10)])
def test_a_model_saved_with_a_removed_option_fails_to_load(maze_dataset, tmp_path, name, value):
    """Saved at the value the model still behaves as, the option is dropped; at any other, load names it."""
    model = tiny(maze_dataset)
    kept = SC_CHANGES[name].neutral
    setattr(model, name, kept)
    model.save(tmp_path / "kept")
    assert name not in SCTD3.load(tmp_path / "kept", dataset=maze_dataset).__dict__
    setattr(model, name, value)
    model.save(tmp_path / "removed")
    with pytest.raises(ValueError, match=f"this model was saved with {name}={value!r}: "):
        SCTD3.load(tmp_path / "removed", dataset=maze_dataset)
    with pytest.raises(ValueError, match=f"SCTD3 no longer has {name}={value!r}: "):
        tiny(maze_dataset, **{name: value})


def test_a_model_saved_with_the_flat_options_loads_with_them_in_their_dicts(maze_dataset, tmp_path):
    """0.1's flat goal reacher and K-Means options, saved as attributes, come back in their dicts (no warning:
    the model loads as it trained)."""
    model = tiny(maze_dataset, goal_reacher_kwargs={"goal_mix": (0.3, 0.4, 0.3)}, clustering_kwargs={"alpha": 0.2})
    model.learn(2)
    del model.goal_reacher_kwargs, model.clustering_kwargs
    model.goal_gamma, model.goal_mix, model.goal_n_step = None, (0.3, 0.4, 0.3), 1
    model.kmeans_alpha, model.kmeans_reseed_after, model.kcenters_interval = 0.2, 100, 1000
    model.with_goal_reacher, model.goal_max_steps, model.bc_alpha, model.experimental = None, 1000, None, {}
    model.save(tmp_path / "old")
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)
        loaded = SCTD3.load(tmp_path / "old", dataset=maze_dataset)
    assert loaded.goal_reacher_kwargs == {"gamma": None, "goal_mix": [0.3, 0.4, 0.3], "n_step": 1}  # saved as json
    assert loaded.clustering_kwargs == {"alpha": 0.2, "reseed_after": 100}
    assert loaded.policy.goal_reacher.goal_mix == (0.3, 0.4, 0.3) and loaded.policy.clusterer.alpha == 0.2
    np.testing.assert_array_equal(loaded.cluster(maze_dataset.observations[:50]),
                                  model.cluster(maze_dataset.observations[:50]))


def test_moved_options_warn_and_keep_working(maze_dataset):
    with pytest.warns(FutureWarning) as caught:
        model = tiny(maze_dataset, kmeans_alpha=0.2, goal_n_step=2)
    assert [str(w.message).split(" instead")[0] for w in caught] == [
        "SCTD3(kmeans_alpha=...) is deprecated: pass clustering_kwargs={'alpha': ...}",
        "SCTD3(goal_n_step=...) is deprecated: pass goal_reacher_kwargs={'n_step': ...}"]
    assert model.clustering_kwargs == {"alpha": 0.2} and model.goal_reacher_kwargs == {"n_step": 2}
    assert model.policy.clusterer.alpha == 0.2 and model.policy.goal_reacher.n_step == 2
    with pytest.warns(FutureWarning, match=r"pass online_kwargs=\{'learning_starts': ...\}"):
        SCTD3("MlpPolicy", MAZE, n_clusters=6, latent_dim=4, batch_size=32, learning_starts=5, policy_kwargs=TINY)
    with pytest.raises(ValueError, match=r"kmeans_alpha and clustering_kwargs\['alpha'\] both given"):
        tiny(maze_dataset, kmeans_alpha=0.2, clustering_kwargs={"alpha": 0.3})


def test_renamed_policy_kwargs_warn_keep_working_and_load_silently(maze_dataset, tmp_path):
    """``feature_dim`` is ``branch_dim`` for all three agents: a warning naming the new key, the same networks;
    a model saved under the old name loads without one; both names at once are an error."""
    nets = {"hidden_dim": 32, "branch_dim": 16}
    agents = {SCTD3: (lambda kw: tiny(maze_dataset, policy_kwargs=kw), TINY),
              FBTD3: (lambda kw: FBTD3("MlpPolicy", MAZE, dataset=maze_dataset, z_dim=4, batch_size=32, seed=0,
                                       policy_kwargs=kw), nets),
              GoalTD3: (lambda kw: GoalTD3("MlpPolicy", MAZE, dataset=maze_dataset, batch_size=32, seed=0,
                                           policy_kwargs=kw), nets)}
    for cls, (make, kwargs) in agents.items():
        old = {("feature_dim" if k == "branch_dim" else k): v for k, v in kwargs.items()}
        with pytest.warns(FutureWarning, match=r"policy_kwargs\['feature_dim'\] is deprecated: pass "
                                               r"policy_kwargs\['branch_dim'\] instead") as caught:
            model = make(old)
        assert len(caught) == 1 and model.policy_kwargs.get("branch_dim") == 16, cls.__name__
        assert caught[0].filename == __file__, (cls.__name__, caught[0].filename)  # it points at the caller
        for a, b in zip(model.policy.parameters(), make(kwargs).policy.parameters(), strict=True):
            assert a.shape == b.shape
        model.policy_kwargs = old  # as a model saved by the previous release holds them
        model.save(tmp_path / cls.__name__)
        with warnings.catch_warnings():
            warnings.simplefilter("error", FutureWarning)
            loaded = cls.load(tmp_path / cls.__name__, dataset=maze_dataset)
        assert loaded.policy_kwargs["branch_dim"] == 16 and "feature_dim" not in loaded.policy_kwargs
    with pytest.raises(ValueError, match="policy_kwargs has both 'feature_dim' and 'branch_dim'"):
        tiny(maze_dataset, policy_kwargs={**TINY, "feature_dim": 16})


def test_every_option_lives_in_one_place_and_is_checked_before_any_data():
    """At most 25 options (SB3's TD3 has 25); combinations that cannot train are one error, before any data."""
    base = [p for p in inspect.signature(ConditionedTD3.__init__).parameters.values()
            if p.kind is not p.VAR_KEYWORD and p.name not in ("self", "policy", "env", "dataset")]
    for cls in (SCTD3, FBTD3, GoalTD3):
        own = [p for p in inspect.signature(cls.__init__).parameters.values()
               if p.kind is not p.VAR_KEYWORD and p.name != "self"]
        names = {p.name for p in own} | ({p.name for p in base} if cls is not SCTD3 else set())
        assert len(names) <= 25, (cls.__name__, len(names))
    with pytest.raises(ValueError, match="policy_kwargs has no key 'kmeans_alpha'"):
        SCTD3.check_options(policy_kwargs={"kmeans_alpha": 0.1})
    with pytest.raises(ValueError, match="batch_size 32 < n_clusters 100"):
        SCTD3.check_options(batch_size=32)
    with pytest.raises(ValueError, match="clustering_kwargs has no key 'alpha' for clustering=None"):
        SCTD3.check_options(clustering=None, clustering_kwargs={"alpha": 0.1})
    with pytest.raises(ValueError, match="goal_mix does nothing under features='laplacian'"):
        SCTD3.check_options(features="laplacian", goal_mix=(0.5, 0.0, 0.5))
    with pytest.raises(ValueError, match="features_kwargs has no key 'n_cells' for features='minpath'"):
        SCTD3.check_options(features_kwargs={"n_cells": 10})
    with pytest.raises(ValueError, match="unexpected keyword argument 'n_cluster'"):
        SCTD3.check_options(n_cluster=10)
    SCTD3.check_options(features="laplacian", goal_reacher_kwargs={})  # a goal reacher for the planning agent


def test_checkpoints_from_before_the_usfa_module_load(maze_dataset):
    """They hold the USFA's networks only under the policy's actor, critic and critic_target names."""
    model = tiny(maze_dataset)
    model.learn(3)
    old = {k: v for k, v in model.policy.state_dict().items() if not k.startswith("usfa.")}
    fresh = tiny(maze_dataset, seed=1)
    fresh.policy.load_state_dict(old)
    obs, w = maze_dataset.observations[:10], np.ones(6) - np.eye(6)[0]
    np.testing.assert_array_equal(fresh.successor_clusters(obs, task=w), model.successor_clusters(obs, task=w))
    assert fresh.policy.usfa.critic is fresh.critic and fresh.policy.usfa.actor is fresh.actor


ALGORITHMS = {
    "sc": lambda data: tiny(data),
    "sc-kcenters": lambda data: tiny(data, clustering="kcenters"),
    "goal": lambda data: GoalTD3("MlpPolicy", gym.make(MAZE), dataset=data, batch_size=32, seed=0,
                                 policy_kwargs={"hidden_dim": 32, "branch_dim": 16}),
    "fb": lambda data: FBTD3("MlpPolicy", gym.make(MAZE), dataset=data, z_dim=4, batch_size=32, seed=0,
                             policy_kwargs={"hidden_dim": 32, "branch_dim": 16, "backward_hidden_dim": 32}),
}


@pytest.mark.parametrize("algo", list(ALGORITHMS))
def test_logging_and_segments_leave_training_unchanged(maze_dataset, algo):
    """Logging draws no random number (SC's cluster statistics: a fixed spread of states): a model trained in one
    call, logging every 7 steps, or in two calls (a dump at the end of each) is the same model, bit for bit."""
    def trained(*calls: int, log_interval: int | None = None) -> dict[str, torch.Tensor]:
        model = ALGORITHMS[algo](maze_dataset)
        for steps in calls:
            model.learn(steps, reset_num_timesteps=False, log_interval=log_interval)
        return model.policy.state_dict()

    once = trained(60)
    for other in (trained(60, log_interval=7), trained(30, 30)):
        differing = [k for k in once if not torch.equal(once[k], other[k])]
        assert not differing, differing
