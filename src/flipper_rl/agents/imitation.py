"""Learning from demonstrations: an aggregated dataset of (observation, expert action) and the
behaviour-cloning update of an actor on it (the data side of DAgger, Ross et al. 2011).

The actor is the same :class:`~flipper_rl.agents.networks.Actor` DDPG trains (paper
architecture: conv branches per camera, dense branches for IMU and proprioception), so an
imitation-trained actor loads, evaluates and fine-tunes like any other checkpoint. Depth is
stored as uint8 codes (:mod:`flipper_rl.depth_codec`) and decoded by the same function as
replay and acting use, so the network sees identical inputs in training and at run time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from flipper_rl.agents.augment import shift_stacks
from flipper_rl.agents.obs import ObsSpec, decode_codes
from flipper_rl.depth_codec import encode_depth


class DemoDataset:
    """Growable store of observations with the expert's action for each.

    Args:
        spec: Observation layout (frame stacks stored as uint8 codes, vectors as float32).
        action_dim: Action size.
        capacity: Most samples kept; beyond it the oldest are overwritten (ring buffer).
    """

    def __init__(self, spec: ObsSpec, action_dim: int, capacity: int = 200_000) -> None:
        if capacity < 1:
            raise ValueError(f"capacity={capacity} must be >= 1")
        self.spec, self.capacity = spec, capacity
        self.data: dict[str, np.ndarray] = {}
        for k in spec.keys:
            dtype = np.uint8 if k.kind == "stack" else np.float32
            self.data[k.name] = np.zeros((capacity, *k.shape), dtype=dtype)
        self.actions = np.zeros((capacity, action_dim), dtype=np.float32)
        self.size = 0
        self.cursor = 0

    def add(self, obs: dict[str, np.ndarray], expert_action: np.ndarray) -> None:
        """Store one observation and the action the expert would take there."""
        raw = self.spec.as_dict(obs)
        i = self.cursor
        for k in self.spec.keys:
            value = raw[k.name]
            self.data[k.name][i] = encode_depth(value) if k.kind == "stack" else np.ravel(value)
        self.actions[i] = expert_action
        self.cursor = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def batch(self, idx: np.ndarray) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """Float tensors for the samples ``idx``: (observation dict, expert actions)."""
        obs = {}
        for k in self.spec.keys:
            arr = torch.from_numpy(self.data[k.name][idx])
            obs[k.name] = decode_codes(arr) if k.kind == "stack" else arr
        return obs, torch.from_numpy(self.actions[idx])

    def state_dict(self) -> dict[str, Any]:
        """The filled part, compact (uint8 depth), for checkpoints."""
        n = self.size
        # Tensors, not arrays: checkpoints load with torch.load(weights_only=True).
        return {"data": {k: torch.from_numpy(v[:n].copy()) for k, v in self.data.items()},
                "actions": torch.from_numpy(self.actions[:n].copy()), "cursor": self.cursor, "size": n}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        n = int(state["size"])
        if n > self.capacity:
            raise ValueError(f"checkpoint holds {n} samples, more than capacity {self.capacity}")
        for k, v in state["data"].items():
            self.data[k][:n] = np.asarray(v)
        self.actions[:n] = np.asarray(state["actions"])
        self.size, self.cursor = n, int(state["cursor"])


@dataclass
class AuxTarget:
    """An auxiliary regression for behaviour cloning: from the actor's encoder features, predict a vector
    the dataset holds and the actor does not read (the ``privileged`` state: the distance to the next edge,
    the flight's rise, the pitch), standardised per entry over the dataset.

    Attributes:
        head: Module from the actor's ``encoder.features_dim`` features to the key's length.
        key: The dataset's vector key it predicts.
        weight: Weight of its mean squared error (standardised units) beside the action error.
        last_loss: The mean auxiliary loss of the last epoch (NaN before one).
    """

    head: nn.Module
    key: str
    weight: float
    last_loss: float = float("nan")


def bc_epoch(actor: nn.Module, optimizer: torch.optim.Optimizer, dataset: DemoDataset,
             batch_size: int, rng: np.random.Generator, shift_px: int = 0, aux: AuxTarget | None = None) -> float:
    """One pass over the dataset in random minibatches, minimising the squared error between
    the actor's and the expert's actions. Returns the mean loss.

    With ``shift_px`` > 0 every depth stack of a minibatch is shifted by up to that many pixels (DrQ's
    random shift, :func:`~flipper_rl.agents.augment.shift_stacks`), its draws seeded from ``rng``: a
    student that memorises its few tens of thousands of samples pixel by pixel does not generalise to
    the states it has not seen.

    With ``aux`` (an :class:`AuxTarget`; the actor must have ``encoder`` and ``from_features``, as
    :class:`~flipper_rl.agents.networks.Actor` does) the encoder's features must also predict the target
    vector, so that they carry what the expert reads and the student cannot (its ``optimizer`` must hold
    the head's parameters too). The returned loss is the action error alone."""
    order = rng.permutation(dataset.size)
    generator = torch.Generator().manual_seed(int(rng.integers(2**63))) if shift_px else None
    if aux is not None and dataset.size:
        column = torch.from_numpy(dataset.data[aux.key][: dataset.size])
        mean, scale = column.mean(0), column.std(0, correction=0).clamp_min(1e-6)  # constant entries: 0 error
    losses, aux_losses = [], []
    actor.train()
    for start in range(0, len(order), batch_size):
        obs, target = dataset.batch(order[start : start + batch_size])
        if generator is not None:
            obs = shift_stacks(obs, dataset.spec, shift_px, generator)
        if aux is None:
            loss = nn.functional.mse_loss(actor(obs), target)
            total = loss
        else:
            features = actor.encoder(obs)
            loss = nn.functional.mse_loss(actor.from_features(features), target)
            aux_loss = nn.functional.mse_loss(aux.head(features), (obs[aux.key] - mean) / scale)
            total = loss + aux.weight * aux_loss
            aux_losses.append(aux_loss.item())
        optimizer.zero_grad(set_to_none=True)
        total.backward()
        optimizer.step()
        losses.append(loss.item())
    actor.eval()
    if aux is not None:
        aux.last_loss = float(np.mean(aux_losses)) if aux_losses else float("nan")
    return float(np.mean(losses)) if losses else float("nan")
