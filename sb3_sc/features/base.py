"""What a feature learner is, and the registry that names them (``SCTD3(features=name)``).

A feature learner owns the latent varphi(s) (Eq. 9's encoder, or another) and one training step on a
batch. It says what it needs: a goal reacher (its targets are the reacher's distances), the dataset
(it draws from it beyond the batch), and whether its latent measures steps itself (then
``model.distance`` reads it). Adding one is one file: a subclass decorated with
:func:`register_feature_learner`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterator
from typing import Any, ClassVar, NamedTuple, TypeVar

import torch
from torch import nn

from sb3_sc.common.networks import OptimizerFactory, adam
from sb3_sc.common.sampler import TransitionBatch, TransitionSampler


class FeatureContext(NamedTuple):
    """What a feature learner may use beside the batch.

    :param goal_reacher: the model's goal reacher (None when it trains none)
    :param sampler: the dataset's sampler (None online)
    """

    goal_reacher: Any = None
    sampler: TransitionSampler | None = None


class FeatureLearner(nn.Module):
    """Base of the feature learners: ``forward(obs)`` is the latent varphi(s), ``train_step`` one update.

    Subclasses take ``(obs_dim, latent_dim, hidden_dim, learning_rate, optimizer, **their_options)``, build
    their networks, then call :meth:`_make_optimizer` once; their own options are ``SCTD3``'s
    ``features_kwargs``.

    :cvar needs_goal_reacher: its targets come from the goal reacher (SCTD3 then always trains one)
    :cvar needs_dataset: it draws from the dataset beyond the batch (offline only)
    :cvar measures_steps: :meth:`steps` reads the latent as a distance in steps (``model.distance`` uses it)
    """

    needs_goal_reacher: ClassVar[bool] = False
    needs_dataset: ClassVar[bool] = False
    measures_steps: ClassVar[bool] = False
    optimizer: torch.optim.Optimizer

    def _make_optimizer(self, learning_rate: float, optimizer: OptimizerFactory = adam) -> None:
        """The optimiser of the parameters that learn (not those of frozen target copies)."""
        self.optimizer = optimizer(self.trained_parameters(), learning_rate)

    def trained_parameters(self) -> Iterator[nn.Parameter]:
        return (p for p in self.parameters() if p.requires_grad)

    def train_step(self, batch: TransitionBatch, context: FeatureContext) -> dict[str, torch.Tensor]:
        """One update on ``batch``; returns scalar tensors to log under ``train/``."""
        raise NotImplementedError

    def steps(self, obs: torch.Tensor, goals: torch.Tensor) -> torch.Tensor:
        """(n,) the latent's distance from ``obs`` to ``goals`` in steps (``measures_steps`` learners only)."""
        raise NotImplementedError(f"{type(self).__name__}'s latent does not measure steps")


FEATURE_LEARNERS: dict[str, type[FeatureLearner]] = {}
"""Name -> feature learner class, filled by :func:`register_feature_learner`."""
ENCODER_SIZES = ("obs_dim", "latent_dim", "hidden_dim", "learning_rate", "optimizer")  # what the policy passes

Learner = TypeVar("Learner", bound=type[FeatureLearner])


def register_feature_learner(name: str) -> Callable[[Learner], Learner]:
    """Class decorator: ``SCTD3(features=name)`` builds this learner.

    :raises ValueError: a name already taken by another class
    """
    def register(cls: Learner) -> Learner:
        if FEATURE_LEARNERS.get(name, cls) is not cls:
            raise ValueError(f"feature learner {name!r} is already {FEATURE_LEARNERS[name].__qualname__}")
        FEATURE_LEARNERS[name] = cls
        return cls
    return register


def feature_learner(name: str) -> type[FeatureLearner]:
    """The learner registered as ``name``.

    :raises ValueError: naming the known learners
    """
    if name not in FEATURE_LEARNERS:
        raise ValueError(f"Unknown features {name!r}: expected one of {tuple(FEATURE_LEARNERS)}")
    return FEATURE_LEARNERS[name]


def feature_options(name: str) -> dict[str, Any]:
    """The ``features_kwargs`` keys of a feature learner and their defaults (its constructor's own arguments;
    ``gamma`` None: the model's)."""
    params = inspect.signature(feature_learner(name).__init__).parameters
    options = {key: p.default for key, p in params.items()
               if key not in ("self", *ENCODER_SIZES) and p.kind is p.POSITIONAL_OR_KEYWORD}
    return {**options, "gamma": None} if "gamma" in options else options
