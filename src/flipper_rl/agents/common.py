"""Small pieces every off-policy agent here shares (DDPG, TD3, recurrent, discrete)."""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Iterator

import torch
from torch import nn


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak update in place: theta' <- tau * theta + (1 - tau) * theta'.

    One foreach lerp over all parameters (theta' + tau * (theta - theta')),
    instead of a Python loop of two kernels per tensor.
    """
    with torch.no_grad():
        targets = list(target.parameters())
        sources = list(source.parameters())
        if len(targets) != len(sources):
            raise ValueError("target and source have different parameter lists")
        torch._foreach_lerp_(targets, sources, tau)


def td_target(rewards: torch.Tensor, terminated: torch.Tensor, next_q: torch.Tensor,
              gamma: float | torch.Tensor) -> torch.Tensor:
    """TD target y = r + gamma (1 - terminated) Q'(s', a').

    Only true terminations (flip, goal) stop bootstrapping; a truncation at the
    time limit has ``terminated = 0`` and bootstraps from Q'. For an n-step batch
    ``gamma`` is the per-sample ``(B, 1)`` discount gamma^m and ``rewards`` the
    discounted m-step sums (pass ``batch.discounts(gamma)``: the float where the
    batch is one-step).
    """
    return rewards + gamma * (1.0 - terminated) * next_q


def make_target(net: nn.Module) -> nn.Module:
    """A frozen deep copy used as target network (theta' = theta at start)."""
    target = copy.deepcopy(net)
    target.requires_grad_(False)
    return target


@contextlib.contextmanager
def frozen(net: nn.Module) -> Iterator[nn.Module]:
    """Temporarily stop gradients into ``net``'s parameters.

    Used for the actor loss -Q(s, mu(s)): gradients must flow *through* the
    critic to the action, but computing the critic's own weight gradients is
    wasted work (measured +13-28 % update speed).
    """
    params = [p for p in net.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield net
    finally:
        for p in params:
            p.requires_grad_(True)


def check_batch_fits(cfg) -> None:
    """Refuse a replay config whose minibatch is larger than its memory (every replay-based agent).

    Raises:
        ValueError: Naming both fields.
    """
    if cfg.batch_size > cfg.buffer_size:
        raise ValueError(f"batch_size={cfg.batch_size} exceeds buffer_size={cfg.buffer_size}")


def descend(optimizer: torch.optim.Optimizer, loss: torch.Tensor, clip: tuple[list, float] | None = None) -> None:
    """One optimiser step down ``loss``'s gradient; ``clip`` = (parameters, max norm) clips it first."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if clip is not None:
        torch.nn.utils.clip_grad_norm_(*clip)
    optimizer.step()


def make_adam(params, lr: float) -> torch.optim.Adam:
    """Adam, fused into one kernel where this torch supports it (+10-20 % on CPU)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):  # older torch or unsupported device
        return torch.optim.Adam(params, lr=lr, foreach=True)


def set_torch_threads(threads: int) -> int:
    """Set intra-op threads (0 keeps torch's default); returns the count in use."""
    if threads > 0:
        torch.set_num_threads(threads)
    return torch.get_num_threads()
