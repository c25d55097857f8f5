"""Polyak averaging, target copies and frozen-critic gradients."""

from __future__ import annotations

import torch
from torch import nn

from flipper_rl.agents.common import frozen, make_adam, make_target, soft_update


def _net(seed: int) -> nn.Module:
    torch.manual_seed(seed)
    return nn.Sequential(nn.Linear(5, 7), nn.LeakyReLU(), nn.Linear(7, 3))


def test_soft_update_is_convex_combination():
    source, target = _net(0), _net(1)
    before = [p.detach().clone() for p in target.parameters()]
    tau = 0.3
    soft_update(target, source, tau)
    for new, old, src in zip(target.parameters(), before, source.parameters(), strict=True):
        torch.testing.assert_close(new, tau * src + (1 - tau) * old, rtol=1e-6, atol=1e-7)


def test_soft_update_extremes():
    source, target = _net(0), _net(1)
    before = [p.detach().clone() for p in target.parameters()]
    soft_update(target, source, 0.0)
    assert all(torch.equal(a, b) for a, b in zip(target.parameters(), before, strict=True))
    soft_update(target, source, 1.0)
    assert all(torch.equal(a, b) for a, b in zip(target.parameters(), source.parameters(),
                                                   strict=True))


def test_repeated_small_tau_converges_geometrically():
    source, target = _net(0), _net(1)
    gap0 = [(s - t).detach().clone() for s, t in zip(source.parameters(), target.parameters(),
                                                      strict=True)]
    for _ in range(100):
        soft_update(target, source, 0.01)
    for g0, s, t in zip(gap0, source.parameters(), target.parameters(), strict=True):
        torch.testing.assert_close(s - t, g0 * 0.99**100, rtol=1e-4, atol=1e-6)


def test_make_target_copies_and_freezes():
    net = _net(0)
    target = make_target(net)
    assert all(not p.requires_grad for p in target.parameters())
    assert all(torch.equal(a, b) for a, b in zip(net.parameters(), target.parameters(),
                                                   strict=True))
    with torch.no_grad():
        next(net.parameters()).add_(1.0)
    assert not torch.equal(next(net.parameters()), next(target.parameters()))


def test_frozen_passes_gradient_through_without_weight_grads():
    critic, actor = _net(0), nn.Linear(4, 5)
    with frozen(critic):
        loss = critic(actor(torch.randn(8, 4))).sum()
    loss.backward()
    assert all(p.grad is None for p in critic.parameters())
    assert all(p.requires_grad for p in critic.parameters())  # restored
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())


def test_make_adam_steps():
    net = _net(0)
    opt = make_adam(net.parameters(), 1e-2)
    before = [p.detach().clone() for p in net.parameters()]
    net(torch.randn(4, 5)).sum().backward()
    opt.step()
    assert all(not torch.equal(a, b) for a, b in zip(net.parameters(), before, strict=True))
