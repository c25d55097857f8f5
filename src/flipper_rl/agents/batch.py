"""The minibatch every off-policy agent learns from (sampled by :mod:`flipper_rl.agents.replay`)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from flipper_rl.agents.obs import ObsSpec


@dataclass
class Batch:
    """A sampled minibatch of float tensors (first dim = batch).

    Attributes:
        obs: Observation dict (depth in metres ``(B, T, H, W)``; vectors ``(B, d)``).
        actions: ``(B, action_dim)`` actions in the agent's [-1, 1] scale.
        rewards: ``(B, 1)``.
        next_obs: Next-observation dict, same layout as ``obs``.
        terminated: ``(B, 1)`` 1.0 where the episode ended in a terminal state
            (no bootstrapping); truncated transitions carry 0.0.
        discount: ``(B, 1)`` bootstrap discount of each sample (gamma^m of an n-step batch), or
            None: one step, the agent's gamma.
    """

    obs: dict[str, torch.Tensor]
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: dict[str, torch.Tensor]
    terminated: torch.Tensor
    discount: torch.Tensor | None = None

    def discounts(self, gamma: float) -> float | torch.Tensor:
        """What multiplies the bootstrapped value: ``discount`` where set, else ``gamma``."""
        return gamma if self.discount is None else self.discount


def batch_to(batch: Batch, device: torch.device) -> Batch:
    """A copy of ``batch`` on ``device``."""
    return Batch({k: v.to(device) for k, v in batch.obs.items()}, batch.actions.to(device),
                 batch.rewards.to(device), {k: v.to(device) for k, v in batch.next_obs.items()},
                 batch.terminated.to(device), None if batch.discount is None else batch.discount.to(device))


def empty_batch(spec: ObsSpec, b: int, action_dim: int, memory_format: torch.memory_format,
                n_step: bool) -> Batch:
    """Uninitialised float tensors of a ``b``-sample batch (depth stacks in ``memory_format``;
    a ``discount`` tensor only for n-step batches), for a replay to fill in place."""
    def obs() -> dict[str, torch.Tensor]:
        out = {}
        for k in spec.keys:
            t = torch.empty((b, *k.shape), dtype=torch.float32)
            out[k.name] = t.contiguous(memory_format=memory_format) if k.kind == "stack" else t
        return out

    return Batch(obs(), torch.empty(b, action_dim), torch.empty(b, 1), obs(), torch.empty(b, 1),
                 torch.empty(b, 1) if n_step else None)
