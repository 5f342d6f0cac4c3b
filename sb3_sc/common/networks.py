"""Networks of Touati et al. (2023) as the paper uses them (Appendix C.1), with batched twin heads.

A conditioned critic pre-processes ``[s, a]`` and ``[s, c]`` (c = task w or goal g) separately
into ``branch_dim`` units each, concatenates them and applies ``n_heads`` twin heads. The twin
heads are one ensemble (stacked weights, one batched matmul), not separate modules.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import itertools
import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn


def orthogonal_init(module: nn.Module) -> None:
    """Orthogonal weights and zero biases for every Linear (controllable_agent's ``weight_init``)."""
    if isinstance(module, nn.Linear):
        nn.init.orthogonal_(module.weight)
        nn.init.zeros_(module.bias)


def preprocessor(in_dim: int, hidden_dim: int, out_dim: int) -> nn.Sequential:
    """Lin, LayerNorm, Tanh, Lin, ReLU: the input branch of every network."""
    return nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.LayerNorm(hidden_dim), nn.Tanh(),
                         nn.Linear(hidden_dim, out_dim), nn.ReLU())


def feature_mlp(in_dim: int, hidden_dim: int, out_dim: int) -> nn.Sequential:
    """Lin, LayerNorm, Tanh, Lin, ReLU, Lin: the state-feature network (phi, B, varphi)."""
    return nn.Sequential(*preprocessor(in_dim, hidden_dim, hidden_dim), nn.Linear(hidden_dim, out_dim))


def _widths(net_arch: Sequence[int] | None, hidden_dim: int) -> list[int]:
    """The heads' hidden widths: ``net_arch``, or the paper's single layer of ``hidden_dim``."""
    widths = [hidden_dim] if net_arch is None else [int(w) for w in net_arch]
    if not widths or min(widths) < 1:
        raise ValueError(f"net_arch must list at least one positive hidden width, got {net_arch}")
    return widths


def split_net_arch(net_arch: list[int] | dict[str, list[int]] | None) -> tuple[list[int] | None, list[int] | None]:
    """SB3's ``net_arch`` as the (actor, critic) heads' hidden widths: one list for both, or
    ``dict(pi=[...], qf=[...])`` (a missing key: the default, one layer of ``hidden_dim``)."""
    if isinstance(net_arch, dict):
        unknown = set(net_arch) - {"pi", "qf"}
        if unknown:
            raise ValueError(f"net_arch keys must be 'pi' and 'qf', got {sorted(unknown)}")
        return net_arch.get("pi"), net_arch.get("qf")
    return net_arch, net_arch


class EnsembleLinear(nn.Module):
    """``n`` independent linear layers applied in one batched matmul: (n, B, in) or (B, in) -> (n, B, out)."""

    def __init__(self, n: int, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n, in_dim, out_dim))
        self.bias = nn.Parameter(torch.zeros(n, 1, out_dim))
        with torch.no_grad():  # each member initialised as an orthogonal nn.Linear(in_dim, out_dim)
            for i in range(n):
                self.weight[i] = nn.init.orthogonal_(torch.empty(out_dim, in_dim)).T

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:
            x = x.expand(self.weight.shape[0], *x.shape)
        return torch.baddbmm(self.bias, x, self.weight)


class ConditionedCritic(nn.Module):
    """Twin heads over ``[pre([s, a]), pre([s, c])]``; input ``sc`` is ``[s, c]`` concatenated.

    :param net_arch: hidden widths of the heads (default ``[hidden_dim]``, the paper's one layer)
    :return: (n_heads, B, out_dim)
    """

    optimizer: torch.optim.Optimizer  # set by the network's owner (target copies have none)

    def __init__(self, obs_dim: int, cond_dim: int, action_dim: int, out_dim: int, hidden_dim: int,
                 branch_dim: int, n_heads: int = 2, net_arch: Sequence[int] | None = None) -> None:
        super().__init__()
        widths = _widths(net_arch, hidden_dim)
        self.obs_dim, self.cond_dim = obs_dim, cond_dim
        self.pre_sa = preprocessor(obs_dim + action_dim, hidden_dim, branch_dim)
        self.pre_sc = preprocessor(obs_dim + cond_dim, hidden_dim, branch_dim)
        self.hidden = EnsembleLinear(n_heads, 2 * branch_dim, widths[0])
        self.deeper = nn.ModuleList(EnsembleLinear(n_heads, a, b) for a, b in itertools.pairwise(widths))
        self.out = EnsembleLinear(n_heads, widths[-1], out_dim)
        self.apply(orthogonal_init)

    def forward(self, sc: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        s = sc[..., : self.obs_dim]
        h = F.relu(self.hidden(torch.cat([self.pre_sa(torch.cat([s, action], -1)), self.pre_sc(sc)], -1)))
        for layer in self.deeper:
            h = F.relu(layer(h))
        return self.out(h)


class ConditionedActor(nn.Module):
    """Deterministic actor mu(s; c) in [-1, 1] over ``[pre(s), pre([s, c])]``; input ``[s, c]``.

    :param net_arch: hidden widths of the head (default ``[hidden_dim]``, the paper's one layer)
    """

    optimizer: torch.optim.Optimizer  # set by the network's owner (target copies have none)

    def __init__(self, obs_dim: int, cond_dim: int, action_dim: int, hidden_dim: int, branch_dim: int,
                 net_arch: Sequence[int] | None = None) -> None:
        super().__init__()
        widths = [2 * branch_dim, *_widths(net_arch, hidden_dim)]
        self.obs_dim, self.cond_dim = obs_dim, cond_dim
        self.pre_s = preprocessor(obs_dim, hidden_dim, branch_dim)
        self.pre_sc = preprocessor(obs_dim + cond_dim, hidden_dim, branch_dim)
        layers: list[nn.Module] = []
        for a, b in itertools.pairwise(widths):
            layers += [nn.Linear(a, b), nn.ReLU()]
        self.head = nn.Sequential(*layers, nn.Linear(widths[-1], action_dim))
        self.apply(orthogonal_init)

    def forward(self, sc: torch.Tensor) -> torch.Tensor:
        h = torch.cat([self.pre_s(sc[..., : self.obs_dim]), self.pre_sc(sc)], -1)
        return torch.tanh(self.head(h))


def smoothed_action(mu: torch.Tensor, sigma: float, clip: float) -> torch.Tensor:
    """mu + clip(N(0, sigma^2), -clip, clip), clamped to (-1, 1) with a straight-through gradient.

    The TD3 target-policy smoothing of facebookresearch/controllable_agent: the gradient
    flows through mu at the noisy action.
    """
    noisy = mu + (torch.randn_like(mu) * sigma).clamp(-clip, clip)
    return noisy - (noisy - noisy.clamp(-1 + 1e-6, 1 - 1e-6)).detach()


def optimize(loss: torch.Tensor, *optimizers: torch.optim.Optimizer) -> None:
    """One gradient step of ``loss`` for each of ``optimizers``: zero their gradients, backpropagate, step
    them in the order given (a loss that trains several networks, as FB's trains F and B, steps them all)."""
    for optimizer in optimizers:
        optimizer.zero_grad(set_to_none=True)
    loss.backward()
    for optimizer in optimizers:
        optimizer.step()


def policy_q(actor: nn.Module, critic: nn.Module, actor_input: torch.Tensor,
             q_of: Callable[[torch.Tensor], torch.Tensor], smoothing: tuple[float, float]) -> tuple[torch.Tensor,
                                                                                                   torch.Tensor]:
    """TD3's actor objective: the twin Q of the actor's action with target smoothing (noise, clip), where the
    gradient reaches the actor through the action only (the critic's weights frozen).

    :param actor_input: ``[s, c]`` of the batch
    :param q_of: the twin Q values (n_twins, B) of actions (B, |A|) under ``critic``, differentiable in the actions
    :return: the actor's actions mu(s; c) and the twin Q values at their smoothed copies
    """
    mu = actor(actor_input)
    with frozen(critic):
        return mu, q_of(smoothed_action(mu, *smoothing))


def td3_networks(*, obs_dim: int, cond_dim: int, action_dim: int, out_dim: int, hidden_dim: int, branch_dim: int,
                 learning_rate: float, actor_arch: Sequence[int] | None = None,
                 critic_arch: Sequence[int] | None = None,
                 optimizer: OptimizerFactory | None = None) -> tuple[ConditionedCritic, ConditionedCritic,
                                                                        ConditionedActor]:
    """The twin critic (``out_dim`` outputs), its frozen target copy and the actor of a conditioned TD3 (the
    goal reacher's and the USFA's), each online network with its optimiser (``optimizer``, default fused Adam)
    as ``.optimizer``; built in this order, so that a seed gives the same weights as before."""
    make_optimizer = optimizer or adam
    critic = ConditionedCritic(obs_dim, cond_dim, action_dim, out_dim, hidden_dim, branch_dim, net_arch=critic_arch)
    critic_target = copy.deepcopy(critic).requires_grad_(False)
    actor = ConditionedActor(obs_dim, cond_dim, action_dim, hidden_dim, branch_dim, net_arch=actor_arch)
    critic.optimizer = make_optimizer(critic.parameters(), learning_rate)
    actor.optimizer = make_optimizer(actor.parameters(), learning_rate)
    return critic, critic_target, actor


def l2_normalize(x: torch.Tensor) -> torch.Tensor:
    """sqrt(d) x / ||x|| per row (controllable_agent's ``L2n``)."""
    return math.sqrt(x.shape[-1]) * F.normalize(x, dim=-1)


@contextlib.contextmanager
def frozen(module: nn.Module) -> Iterator[None]:
    """Temporarily stop gradients into ``module``'s parameters (gradients still flow through it).

    The actor losses differentiate Q through the critic; without this, backward would also compute
    the critic's weight gradients, only to discard them.
    """
    params = [p for p in module.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


OptimizerFactory = Callable[[Iterable[nn.Parameter], float], torch.optim.Optimizer]


def optimizer_factory(optimizer_class: type[torch.optim.Optimizer] = torch.optim.Adam,
                      optimizer_kwargs: dict[str, Any] | None = None) -> OptimizerFactory:
    """SB3's ``optimizer_class`` and ``optimizer_kwargs`` as a function of (parameters, learning rate).

    Adam is fused unless ``optimizer_kwargs`` sets ``fused``: one op for all parameters (about 2x faster
    than the per-tensor loop on CPU at these sizes, see results/update_speed/update_speed.md; torch >= 2.4 on CPU).
    """
    kwargs = dict(optimizer_kwargs or {})
    if optimizer_class is torch.optim.Adam:
        kwargs.setdefault("fused", True)
    return functools.partial(_make_optimizer, optimizer_class, kwargs)


def _make_optimizer(optimizer_class: type[torch.optim.Optimizer], kwargs: dict[str, Any],
                    params: Iterable[nn.Parameter], lr: float) -> torch.optim.Optimizer:
    return optimizer_class(params, lr=lr, **kwargs)  # type: ignore[call-arg]  # as SB3's policies


adam: OptimizerFactory = optimizer_factory()  # the default: fused Adam


def soft_update(source: nn.Module, target: nn.Module, tau: float) -> None:
    """Polyak averaging target <- (1 - tau) target + tau source, in one foreach op."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
