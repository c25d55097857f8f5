"""Which matrix-multiply kernel the gradient updates' wide dense layers use (CPU, float32).

The widest layer of every actor and critic is the first dense layer on the conv features (3200 -> 256
on the stairs): about a third of an update's time. torch runs it through MKL's sgemm, which on an AMD
CPU takes its AVX2 path even where the CPU has AVX-512; oneDNN (torch's own conv library, already
behind every conv here) dispatches on the instruction set and runs the same product about twice as
fast on the AVX-512 AMD EPYC of docs/speed.md (2026-12-25). So inside a gradient update
(:func:`update_kernels`), a :class:`~flipper_rl.agents.networks.WideLinear` multiplies with oneDNN
where :data:`UPDATE_GEMM` says so.

The maths is the same (x W^T + b in float32, and its two gradients); the summation order is not, so
the forward and the input gradient differ from MKL's in the last bits (about 1e-6 of the values) and a
run's later figures follow other bits than they did under MKL. Acting, evaluation and export never
enter :func:`update_kernels`, so a trained policy's actions are MKL's as before, bit for bit.

``UPDATE_GEMM`` comes from the environment variable ``FLIPPER_RL_UPDATE_GEMM``:

* ``auto`` (the default): oneDNN on AMD CPUs with AVX-512 (where it was measured faster), MKL elsewhere
  (where the bits of every earlier run stay as they were);
* ``onednn``: oneDNN wherever torch has it;
* ``blas``: MKL (torch's ``F.linear``) everywhere.
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable
from typing import TypeVar

import torch
import torch.nn.functional as F

CHOICES = ("auto", "onednn", "blas")
"""The values of ``FLIPPER_RL_UPDATE_GEMM``."""

_F = TypeVar("_F", bound=Callable)
_active = threading.local()  # inside a gradient update of this thread


def _linear_op():
    """oneDNN's dense product ``Y = X W^T (+ b)`` on plain float tensors, or None without oneDNN."""
    if not torch.backends.mkldnn.is_available():
        return None
    return getattr(getattr(torch.ops, "mkldnn", None), "_linear_pointwise", None)


def _amd_avx512() -> bool:
    """An AMD CPU that torch runs with AVX-512 kernels (Linux: the vendor from /proc/cpuinfo)."""
    if torch.backends.cpu.get_cpu_capability() != "AVX512":
        return False
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            return any(line.startswith("vendor_id") and "AuthenticAMD" in line for line in f)
    except OSError:
        return False


def resolve(choice: str) -> bool:
    """Whether ``choice`` (one of :data:`CHOICES`) means oneDNN on this machine.

    Raises:
        ValueError: Another value, named with the allowed ones.
    """
    if choice not in CHOICES:
        raise ValueError(f"FLIPPER_RL_UPDATE_GEMM={choice!r}; allowed: {', '.join(CHOICES)}")
    if choice == "blas" or _LINEAR is None:
        return False
    return choice == "onednn" or _amd_avx512()


_LINEAR = _linear_op()

UPDATE_GEMM = os.environ.get("FLIPPER_RL_UPDATE_GEMM", "auto")
"""The setting this process runs with (read once, at import)."""
USE_ONEDNN = resolve(UPDATE_GEMM)
"""Whether the updates' wide layers multiply with oneDNN here (tests may set it)."""


def update_kernels(gradient_step: _F) -> _F:
    """Decorate an algorithm's ``gradient_step``: its wide layers use the update kernel while it runs
    (re-entrant; the previous state comes back however the step ends)."""

    @functools.wraps(gradient_step)
    def step(*args, **kwargs):
        before = getattr(_active, "on", False)
        _active.on = True
        try:
            return gradient_step(*args, **kwargs)
        finally:
            _active.on = before

    return step  # type: ignore[return-value]


class _OneDNNLinear(torch.autograd.Function):
    """x W^T + b and its gradients, each product one oneDNN call."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
        ctx.save_for_backward(x, weight)
        ctx.has_bias = bias is not None
        return _LINEAR(x, weight, bias, "none", [], "")

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        x, weight = ctx.saved_tensors
        op = _LINEAR
        grad_x = grad_w = grad_b = None
        if ctx.needs_input_grad[0]:  # grad W: (B, out) x (out, in), W^T read in place
            grad_x = op(grad, weight.t(), None, "none", [], "")
        if ctx.needs_input_grad[1]:  # grad^T x: (out, B) x (B, in), the weight's own layout
            grad_w = op(grad.t().contiguous(), x.t(), None, "none", [], "")
        if ctx.has_bias and ctx.needs_input_grad[2]:
            grad_b = grad.sum(0)
        return grad_x, grad_w, grad_b


def wide_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """``F.linear(x, weight, bias)``; inside :func:`update_kernels` with :data:`USE_ONEDNN`, a 2-D
    float32 CPU product outside autocast runs through oneDNN."""
    if not (USE_ONEDNN and getattr(_active, "on", False) and x.dim() == 2 and x.dtype == torch.float32
            and x.device.type == "cpu" and not torch.is_autocast_enabled("cpu")):
        return F.linear(x, weight, bias)
    if torch.is_grad_enabled() and (x.requires_grad or weight.requires_grad
                                    or (bias is not None and bias.requires_grad)):
        return _OneDNNLinear.apply(x, weight, bias)
    return _LINEAR(x, weight, bias, "none", [], "")
