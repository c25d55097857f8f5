"""The observation encoder every network shares (:class:`ObsEncoder`, the SB3 "features extractor").

One branch per observation key: a linear-activation conv branch per depth stack (the paper's choice: no
nonlinearity inside the conv branches) and a dense LeakyReLU branch per vector. Its sizes and the reasons
for the conv layout are in :mod:`flipper_rl.agents.networks`, which builds the heads on top of it.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import ObsSpec


def input_memory_format(net: str) -> torch.memory_format:
    """Layout in which replay should hand depth batches ``(B, T, H, W)`` to ``net``.

    2-D nets treat T as channels, so channels_last is what their convs want;
    3-D nets add a size-1 channel axis, for which the plain layout already is
    channels_last_3d.
    """
    return torch.channels_last if net == "2d" else torch.contiguous_format


def _conv_out(size: int, kernel: int, stride: int) -> int:
    return (size - kernel) // stride + 1


class ConvBranch(nn.Module):
    """Linear-activation conv branch for one ``(T, H, W)`` depth stack.

    Args:
        shape: ``(T, H, W)`` of one stack.
        net: ``"2d"`` (frames as channels) or ``"3d"`` (time kept, kernel 1 in time).
        filters: Output channels of each conv layer.
        kernels: Spatial kernel of each conv layer (stride 2 everywhere).
        channels_last: Use channels_last inputs/weights (False only for baselines).
    """

    def __init__(
        self,
        shape: Sequence[int],
        net: str = "2d",
        filters: Sequence[int] = (16, 32),
        kernels: Sequence[int] = (4, 3),
        channels_last: bool = True,
    ) -> None:
        super().__init__()
        if len(filters) != len(kernels):
            raise ValueError("conv filters and kernels must have the same length")
        t, h, w = shape
        self.net = net
        layers: list[nn.Module] = []
        in_ch = t if net == "2d" else 1
        for f, k in zip(filters, kernels, strict=True):
            if net == "2d":
                layers.append(nn.Conv2d(in_ch, f, k, stride=2))
            else:
                layers.append(nn.Conv3d(in_ch, f, (1, k, k), stride=(1, 2, 2)))
            in_ch, h, w = f, _conv_out(h, k, 2), _conv_out(w, k, 2)
            if h < 1 or w < 1:
                raise ValueError(f"conv_filters={tuple(filters)!r}: {len(filters)} stride-2 layers do not fit "
                                 f"a {shape[1]}x{shape[2]} input; use fewer layers")
        self.convs = nn.Sequential(*layers)  # no activations: the paper's linear branches
        self.out_dim = in_ch * h * w * (1 if net == "2d" else t)
        self.memory_format = None
        if channels_last:
            self.memory_format = torch.channels_last if net == "2d" else torch.channels_last_3d
            for p in self.convs.parameters():
                if p.dim() >= 4:
                    p.data = p.data.contiguous(memory_format=self.memory_format)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, T, H, W)`` metres -> ``(B, out_dim)`` features."""
        if self.net == "3d":
            x = x.unsqueeze(1)
        if self.memory_format is None:
            return self.convs(x).flatten(1)
        y = self.convs(x.contiguous(memory_format=self.memory_format))  # no-op for replay batches
        # channels-last order (C innermost) is a free view; NCHW order would copy
        return y.movedim(1, -1).flatten(1)


def dense_branch(in_dim: int, out_dim: int, slope: float) -> nn.Sequential:
    """Linear + LeakyReLU branch for a vector input (IMU, proprio, action)."""
    return nn.Sequential(nn.Linear(in_dim, out_dim), nn.LeakyReLU(slope))


class Pick(nn.Module):
    """The entries ``index`` of the last axis (a vector branch that leaves some entries unread)."""

    def __init__(self, index: Sequence[int]) -> None:
        super().__init__()
        self.register_buffer("index", torch.tensor(tuple(index), dtype=torch.long))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.index_select(-1, self.index)


class ObsEncoder(nn.Module):
    """Observation dict -> concatenated branch features (the SB3 "features extractor").

    Args:
        spec: Observation layout.
        net: Conv variant for stack keys (``"2d"`` or ``"3d"``).
        conv_filters: Filters per conv layer.
        vector_dim: Width of each vector key's dense branch.
        leaky_slope: Negative slope of the LeakyReLUs.
        channels_last: Conv layout (keep True; False reproduces a plain baseline).
        keep: For a vector key, the indices of its entries the branch reads (all if absent).
    """

    def __init__(
        self,
        spec: ObsSpec,
        net: str = "2d",
        conv_filters: Sequence[int] = (16, 32),
        vector_dim: int = 64,
        leaky_slope: float = 0.01,
        channels_last: bool = True,
        keep: dict[str, tuple[int, ...]] | None = None,
    ) -> None:
        super().__init__()
        kernels = (4, 3, 3, 3, 3)[: len(conv_filters)]
        self.branches = nn.ModuleDict()
        for k in spec.keys:
            if k.kind == "stack":
                self.branches[k.name] = ConvBranch(k.shape, net, conv_filters, kernels,
                                                   channels_last)
            elif keep and k.name in keep:
                self.branches[k.name] = nn.Sequential(Pick(keep[k.name]),
                                                      dense_branch(len(keep[k.name]), vector_dim, leaky_slope))
            else:
                self.branches[k.name] = dense_branch(k.shape[0], vector_dim, leaky_slope)
        self.features_dim = sum(
            b.out_dim if isinstance(b, ConvBranch) else vector_dim for b in self.branches.values()
        )

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Dict of ``(B, ...)`` tensors -> ``(B, features_dim)``."""
        return torch.cat([branch(obs[name]) for name, branch in self.branches.items()], dim=1)


def build_encoder(spec: ObsSpec, cfg: NetConfig, channels_last: bool = True,
                  keep: dict[str, tuple[int, ...]] | None = None) -> ObsEncoder:
    """An observation encoder with the architecture of ``cfg`` (draws from torch's global RNG); ``keep`` as
    :class:`ObsEncoder`'s."""
    return ObsEncoder(spec, cfg.net, cfg.conv_filters, cfg.vector_dim, cfg.leaky_slope, channels_last, keep)
