"""A new feature learner is one class and one registry line; SCTD3 then trains it like its own."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch

from sb3_sc import SCTD3
from sb3_sc.common.networks import OptimizerFactory, adam, feature_mlp, optimize
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.features import FEATURE_LEARNERS, FeatureContext, FeatureLearner, register_feature_learner

MAZE = "SC/point_mass_maze-v0"
TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}


class NextStateLatent(FeatureLearner):
    """A toy learner: the latent from which a linear head predicts the next state (a forward model's code)."""

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4,
                 optimizer: OptimizerFactory = adam, weight: float = 1.0) -> None:
        super().__init__()
        self.weight = weight
        self.net = feature_mlp(obs_dim, hidden_dim, latent_dim)
        self.head = torch.nn.Linear(latent_dim, obs_dim)
        self._make_optimizer(learning_rate, optimizer)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)

    def train_step(self, batch: TransitionBatch, context: FeatureContext) -> dict[str, torch.Tensor]:
        loss = self.weight * (self.head(self(batch.observations)) - batch.next_observations).pow(2).mean()
        optimize(loss, self.optimizer)
        return {"latent_loss": loss.detach()}


@pytest.fixture
def registered():
    register_feature_learner("next_state")(NextStateLatent)  # the one registry line
    yield
    del FEATURE_LEARNERS["next_state"]


def test_a_registered_learner_trains_inside_sctd3(registered, maze_dataset, tmp_path):
    model = SCTD3("MlpPolicy", gym.make(MAZE), dataset=maze_dataset, features="next_state", n_clusters=6,
                  latent_dim=4, batch_size=32, seed=0, features_kwargs={"weight": 2.0}, policy_kwargs=TINY)
    before = model.policy.encoder.head.weight.clone()
    model.learn(10)
    encoder = model.policy.encoder
    assert isinstance(encoder, NextStateLatent) and encoder.weight == 2.0 and model.policy.goal_reacher is None
    assert not torch.equal(encoder.head.weight, before) and "latent_loss" in model._last_logs
    assert model.features(maze_dataset.observations[:5]).shape == (5, 6)  # one-hot clusters of its latent
    model.save(tmp_path / "model")
    loaded = SCTD3.load(tmp_path / "model", dataset=maze_dataset)
    torch.testing.assert_close(loaded.policy.encoder.head.weight, encoder.head.weight)
    with pytest.raises(ValueError, match="features_kwargs has no key 'alpha' for features='next_state'; its keys: "
                                         "weight"):
        SCTD3.check_options(features="next_state", features_kwargs={"alpha": 1.0})
    with pytest.raises(ValueError, match="distance\\(\\) needs a goal reacher"):
        model.distance(maze_dataset.observations[:2], maze_dataset.observations[2:4])


def test_the_registry_names_the_learners_and_refuses_a_taken_name(registered):
    with pytest.raises(ValueError, match=r"Unknown features 'pixels': expected one of \('minpath', 'graph', "
                                         r"'laplacian', 'temporal', 'next_state'\)"):
        SCTD3.check_options(features="pixels")
    with pytest.raises(ValueError, match="feature learner 'minpath' is already MinpathEncoder"):
        register_feature_learner("minpath")(NextStateLatent)
