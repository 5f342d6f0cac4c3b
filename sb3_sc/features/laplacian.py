"""The Laplacian encoder (Wu et al., 2019), as controllable_agent trains it."""

from __future__ import annotations

import torch

from sb3_sc.common.networks import OptimizerFactory, adam, feature_mlp, l2_normalize, optimize, orthogonal_init
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.features.base import FeatureContext, FeatureLearner, register_feature_learner


@register_feature_learner("laplacian")
class LaplacianEncoder(FeatureLearner):
    """phi(s), sqrt(d)-normalised, minimising ||phi(s) - phi(s')||^2 plus an orthonormality term (weight 1).

    controllable_agent's Laplacian loss:
    L = mean (phi(s) - phi(s'))^2 + [mean_{i != j} (phi phi^T)_ij^2 - 2 mean_i (phi phi^T)_ii].
    """

    def __init__(self, obs_dim: int, latent_dim: int = 50, hidden_dim: int = 256, learning_rate: float = 5e-4,
                 optimizer: OptimizerFactory = adam, ortho_coef: float = 1.0) -> None:
        super().__init__()
        self.ortho_coef = ortho_coef
        self.net = feature_mlp(obs_dim, hidden_dim, latent_dim)
        self.net.apply(orthogonal_init)
        self._make_optimizer(learning_rate, optimizer)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return l2_normalize(self.net(obs))

    def train_step(self, batch: TransitionBatch, context: FeatureContext) -> dict[str, torch.Tensor]:
        n = len(batch.observations)
        phi = self(torch.cat([batch.observations, batch.next_observations]))
        phi_s, phi_next = phi[:n], phi[n:]
        smooth = (phi_s - phi_next).pow(2).mean()
        cov = phi_s @ phi_s.T
        off_diag = ~torch.eye(n, dtype=torch.bool, device=cov.device)
        ortho = cov[off_diag].pow(2).mean() - 2 * cov.diagonal().mean()
        loss = smooth + self.ortho_coef * ortho
        optimize(loss, self.optimizer)
        return {"latent_loss": loss.detach(), "laplacian_ortho": ortho.detach()}
