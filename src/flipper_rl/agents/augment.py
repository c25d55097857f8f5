"""Image augmentation of replay batches: DrQ's random shift (Yarats et al. 2021) for depth stacks.

Each depth stack in a batch is padded by ``pad`` pixels (edges replicated) and cropped back to
its size at a random offset: the same offset for the 4 frames of one stack (so motion between
frames is kept), an independent one per sample, per camera and for ``obs`` and ``next_obs``.
Vectors (IMU, proprioception, privileged state) are untouched. Off (``pad = 0``) by default.
"""

from __future__ import annotations

import dataclasses

import torch
import torch.nn.functional as F

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.obs import ObsSpec


def random_shift(depth: torch.Tensor, pad: int, generator: torch.Generator) -> torch.Tensor:
    """``(B, T, H, W)`` depth stacks, each shifted by up to ``pad`` px in x and y (one draw per stack)."""
    if pad == 0:
        return depth
    b, t, h, w = depth.shape
    padded = F.pad(depth.contiguous(), (pad, pad, pad, pad), mode="replicate")
    dy = torch.randint(0, 2 * pad + 1, (b,), generator=generator, device=depth.device)
    dx = torch.randint(0, 2 * pad + 1, (b,), generator=generator, device=depth.device)
    rows = (dy[:, None] + torch.arange(h, device=depth.device))[:, None, :, None]
    cols = (dx[:, None] + torch.arange(w, device=depth.device))[:, None, None, :]
    batch = torch.arange(b, device=depth.device)[:, None, None, None]
    frames = torch.arange(t, device=depth.device)[None, :, None, None]
    return padded[batch, frames, rows, cols]  # the conv branch puts it in its own layout

def shift_stacks(obs: dict[str, torch.Tensor], spec: ObsSpec, pad: int,
                 generator: torch.Generator) -> dict[str, torch.Tensor]:
    """A copy of a batch of observations with every depth stack randomly shifted, in the dict's order."""
    names = [k.name for k in spec.stack_keys]
    return {k: random_shift(v, pad, generator) if k in names else v for k, v in obs.items()}


def augment_batch(batch: Batch, spec: ObsSpec, pad: int, generator: torch.Generator) -> Batch:
    """A copy of ``batch`` with every depth stack of ``obs`` and ``next_obs`` randomly shifted."""
    if pad == 0:
        return batch
    return dataclasses.replace(batch, obs=shift_stacks(batch.obs, spec, pad, generator),
                               next_obs=shift_stacks(batch.next_obs, spec, pad, generator))
