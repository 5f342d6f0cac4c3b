"""n-step TD targets over a batch's window of later states (:meth:`TransitionBatch.window`)."""

from __future__ import annotations

import torch


def n_step_return(values: torch.Tensor, later: torch.Tensor, discounts: torch.Tensor, valid: torch.Tensor,
                  gamma: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The n-step part of a TD target: sum_{k<m} gamma^k values_k (values_k earned on reaching s_{t+k+1}:
    a reward or reward features, (m, B, d)), the bootstrap state s_{t+m} and its weight gamma^m, with
    m <= n stopping at the episode's end; nothing counts after a zero discount (a terminal), where the
    weight is 0. For n = 1: values_0, s' and gamma * discount."""
    window = len(values)
    alive = torch.cat([torch.ones_like(discounts[:1]), discounts[:-1]]).cumprod(0) * valid  # (m, B)
    powers = gamma ** torch.arange(window, device=values.device, dtype=values.dtype)
    summed = (powers[:, None, None] * alive.unsqueeze(-1) * values).sum(0)
    last = valid.sum(0) - 1  # valid is a prefix: the last state still in the episode
    cols = torch.arange(values.shape[1], device=values.device)
    boot = gamma ** (last + 1).to(values.dtype) * alive[last, cols] * discounts[last, cols]
    return summed, later[last, cols], boot
