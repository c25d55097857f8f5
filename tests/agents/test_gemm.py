"""The update kernel of the wide dense layers (flipper_rl.agents.gemm): the same maths as F.linear
inside a gradient update, F.linear itself everywhere else."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from flipper_rl.agents import gemm
from flipper_rl.agents.networks import WideLinear

needs_onednn = pytest.mark.skipif(gemm._LINEAR is None, reason="torch built without oneDNN")


@pytest.fixture
def onednn(monkeypatch):
    monkeypatch.setattr(gemm, "USE_ONEDNN", True)


def _inputs(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(64, 3200, generator=g, requires_grad=True)
    w = (0.02 * torch.randn(256, 3200, generator=g)).requires_grad_()
    b = (0.02 * torch.randn(256, generator=g)).requires_grad_()
    return x, w, b


def _grads(out: torch.Tensor, *leaves: torch.Tensor) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    return list(torch.autograd.grad(out, leaves, torch.randn(out.shape, generator=g)))


@needs_onednn
def test_inside_an_update_the_product_and_its_gradients_are_f_linears_to_float32_rounding(onednn):
    x, w, b = _inputs()
    ref = F.linear(x, w, b)
    fast = gemm.update_kernels(gemm.wide_linear)(x, w, b)
    torch.testing.assert_close(fast, ref, rtol=1e-5, atol=1e-5)
    for got, want in zip(_grads(fast, x, w, b), _grads(ref, x, w, b), strict=True):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)


@needs_onednn
def test_only_the_gradients_asked_for_are_made(onednn):
    x, w, b = _inputs()
    x.requires_grad_(False)
    out = gemm.update_kernels(gemm.wide_linear)(x, w, None)
    (gw,) = torch.autograd.grad(out.sum(), [w])
    torch.testing.assert_close(gw, torch.autograd.grad(F.linear(x, w).sum(), [w])[0], rtol=1e-5, atol=1e-5)
    with torch.no_grad():  # no graph: the plain product
        assert not gemm.update_kernels(gemm.wide_linear)(x, w, b).requires_grad


def test_outside_an_update_it_is_f_linear_bit_for_bit(onednn):
    x, w, b = _inputs()
    ref = F.linear(x, w, b)
    assert torch.equal(gemm.wide_linear(x, w, b), ref)
    for got, want in zip(_grads(gemm.wide_linear(x, w, b), x, w, b), _grads(ref, x, w, b), strict=True):
        assert torch.equal(got, want)


def test_blas_keeps_f_linear_inside_updates_too(monkeypatch):
    monkeypatch.setattr(gemm, "USE_ONEDNN", False)
    x, w, b = _inputs()
    assert torch.equal(gemm.update_kernels(gemm.wide_linear)(x, w, b), F.linear(x, w, b))


def test_autocast_keeps_f_linear(onednn):
    x, w, b = _inputs()

    @gemm.update_kernels
    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return gemm.wide_linear(x, w, b)

    assert step().dtype == torch.bfloat16


def test_update_kernels_nests_and_restores_after_an_error():
    seen = []

    @gemm.update_kernels
    def inner():
        seen.append(gemm._active.on)
        raise RuntimeError("boom")

    @gemm.update_kernels
    def outer():
        with pytest.raises(RuntimeError):
            inner()
        seen.append(gemm._active.on)

    outer()
    assert seen == [True, True] and not getattr(gemm._active, "on", False)


def test_settings():
    assert gemm.resolve("blas") is False
    assert gemm.resolve("onednn") is (gemm._LINEAR is not None)
    with pytest.raises(ValueError, match="allowed: auto, onednn, blas"):
        gemm.resolve("mkl")


def test_a_wide_linear_is_an_nn_linear_with_the_same_draws_and_state():
    torch.manual_seed(3)
    plain = nn.Linear(40, 7)
    torch.manual_seed(3)
    wide = WideLinear(40, 7)
    assert isinstance(wide, nn.Linear) and plain.state_dict().keys() == wide.state_dict().keys()
    assert all(torch.equal(a, b) for a, b in zip(plain.state_dict().values(), wide.state_dict().values(), strict=True))


@needs_onednn
@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_an_update_under_onednn_follows_the_blas_update_and_acting_stays_bit_for_bit(algo, monkeypatch):
    from flipper_rl.agents.net_config import NetConfig
    from flipper_rl.agents.obs import ObsSpec
    from flipper_rl.agents.registry import algorithm
    from flipper_rl.bench.update import fill_replay, flipper_space

    spec = ObsSpec.from_space(flipper_space())
    runs = {}
    for use in (False, True):
        monkeypatch.setattr(gemm, "USE_ONEDNN", use)
        torch.manual_seed(0)
        config_cls, agent_cls = algorithm(algo)
        extra = {"network": NetConfig(twin_shared_encoder=True)} if algo != "ddpg" else {}
        agent = agent_cls(config_cls(batch_size=16, buffer_size=300, **extra), spec,
                          spaces.Box(-1.0, 1.0, (2,), np.float32), np.random.SeedSequence(0))
        fill_replay(agent.buffer, 300, np.random.default_rng(0))
        obs = agent.buffer.sample(1).obs
        before = agent.deterministic(obs)
        stats = [agent.gradient_step(agent.buffer.sample(16)) for _ in range(4)]
        runs[use] = before, {k: float(v) for k, v in stats[-1].items()}, agent.critic.state_dict()
    (act0, stats0, critic0), (act1, stats1, critic1) = runs[False], runs[True]
    assert np.array_equal(act0, act1)  # acting never enters the update kernel
    assert stats0.keys() == stats1.keys()
    for k in stats0:
        assert stats1[k] == pytest.approx(stats0[k], rel=1e-3, abs=1e-5), k
    for k in critic0:
        torch.testing.assert_close(critic1[k], critic0[k], rtol=1e-3, atol=1e-4)
