"""Sequence replay for recurrent agents: steps in arrival order, sampled as windows.

The memory is a ring of *observation rows* in the order they arrived. An episode of ``n``
steps takes ``n + 1`` rows, o_0 ... o_n: row t holds what a recurrent actor reads at step t
(the newest depth frame of each camera, as uint8 codes of :mod:`flipper_rl.depth_codec`, and
every vector key, the IMU, proprioception and the privileged state included), and, when it is
a *transition* (``valid``), the action taken, the reward and ``terminated``; its next
observation is then row t + 1. The last row of an episode (its final observation) and the
newest row of the episode in progress are not transitions. ``start`` marks each episode's o_0.
So every transition has its next observation, and a critic target can use pi(.|h_{t+1}).

:meth:`SequenceReplay.sample` draws a *train start* s uniformly among the stored transitions
(with replacement, from its seeded numpy Generator) and returns the rows
``s - burn_in ... s + train_len`` (``burn_in + train_len + 1`` rows: the last one is the next
observation of the last train step). Windows are padded and masked, not confined to one
episode, so short episodes (a flip after a few steps) are sampled like long ones:

* ``reset[j] = 1``: zero the memory before row j: row j starts an episode, or row j - 1 is not
  stored (j = 0, or before the oldest live row: older rows were overwritten, so the burn-in
  then starts from the zero state at the oldest row kept). Rows that are not stored are filled
  with the nearest stored row and never reach an output that counts;
* ``mask[k] = 1``: train step k (row s + k) is a transition of the train start's episode (the
  steps s ... s + k all are); past the episode's last transition the steps are padding.

Every train step has a full burn-in when its episode has ``burn_in`` earlier rows stored; the
first ``train_len - 1`` steps of an episode are train steps of fewer windows than later ones
(step p of an episode lies in p + 1 windows' train part, later ones in ``train_len``).
Eviction never hands out overwritten rows: every row index is clamped into the live range
``[count - capacity, count)`` before it is read.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from flipper_rl.agents.obs import ObsSpec, decode_codes
from flipper_rl.depth_codec import encode_depth


@dataclass
class SeqBatch:
    """Sampled windows, first dims ``(B, S)`` with ``S = burn_in + train_len + 1`` rows.

    Attributes:
        obs: Per key ``(B, S, ...)`` float tensors: stacks ``(B, S, 1, H, W)`` in metres (the newest
            frame of each step), vectors ``(B, S, d)``.
        reset: ``(B, S)``: 1.0 where the memory is zeroed before the row.
        actions: ``(B, train_len, action_dim)`` of the train steps (rows burn_in ... S - 2).
        rewards: ``(B, train_len, 1)``.
        terminated: ``(B, train_len, 1)``: 1.0 where the step ended in a terminal state.
        mask: ``(B, train_len, 1)``: 1.0 where the train step counts (same episode as the train start).
    """

    obs: dict[str, torch.Tensor]
    reset: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    mask: torch.Tensor


class SequenceReplay:
    """Ring buffer of ``capacity`` observation rows, sampled as windows of consecutive steps.

    Args:
        spec: The env's observation layout (stacks keep only their newest frame).
        action_dim: Number of action components.
        capacity: Rows kept (one per step, plus one per episode); the oldest are overwritten.
        burn_in: Rows before each train start that only warm the memory up.
        train_len: Train steps per window.
        seed: Seed of the sampler's numpy Generator.
        device: Device the batches are returned on.
    """

    def __init__(self, spec: ObsSpec, action_dim: int, capacity: int, burn_in: int, train_len: int,
                 seed: int = 0, device: str | torch.device = "cpu") -> None:
        if capacity < burn_in + train_len + 1 or train_len < 1 or burn_in < 0:
            raise ValueError(f"capacity={capacity} must hold one window of burn_in={burn_in} + "
                             f"train_len={train_len} + 1 rows (train_len >= 1, burn_in >= 0)")
        self.spec, self.capacity, self.device = spec, capacity, torch.device(device)
        self.burn_in, self.train_len = burn_in, train_len
        n = capacity
        self._frames = {k.name: np.zeros((n, *k.shape[1:]), np.uint8) for k in spec.stack_keys}
        self._vec = {k.name: np.zeros((n, k.shape[0]), np.float32) for k in spec.vector_keys}
        self._actions = np.zeros((n, action_dim), np.float32)
        self._rewards = np.zeros((n, 1), np.float32)
        self._terminated = np.zeros((n, 1), np.float32)
        self._start = np.zeros(n, bool)
        self._valid = np.zeros(n, bool)
        self._count = 0  # rows ever written (a row's id is its position in that sequence)
        self._open = False  # the newest row is the pending observation of an episode in progress
        self._rng = np.random.default_rng(seed)

    def _arrays(self) -> dict[str, np.ndarray]:
        out = {f"frames/{k}": v for k, v in self._frames.items()}
        out.update({f"vec/{k}": v for k, v in self._vec.items()})
        for name in ("actions", "rewards", "terminated", "start", "valid"):
            out[name] = getattr(self, "_" + name)
        return out

    def __len__(self) -> int:
        """Stored transitions (rows that can be a train step)."""
        return int(self._valid.sum())

    @property
    def live(self) -> tuple[int, int]:
        """Ids ``[lo, hi)`` of the rows kept."""
        return max(0, self._count - self.capacity), self._count

    # ----------------------------------------------------------------- storage
    def _row(self, obs: Any) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        d = self.spec.as_dict(obs)
        return ({k: encode_depth(np.asarray(d[k])[-1]) for k in self._frames},
                {k: np.asarray(d[k], np.float32).reshape(-1) for k in self._vec})

    def _push(self, row: tuple[dict, dict], start: bool) -> None:
        i = self._count % self.capacity
        frames, vec = row
        for k, v in frames.items():
            self._frames[k][i] = v
        for k, v in vec.items():
            self._vec[k][i] = v
        self._start[i], self._valid[i] = start, False
        self._count += 1

    def _is_newest(self, row: tuple[dict, dict]) -> bool:
        i = (self._count - 1) % self.capacity
        frames, vec = row
        return (all(np.array_equal(self._frames[k][i], v) for k, v in frames.items())
                and all(np.array_equal(self._vec[k][i], v) for k, v in vec.items()))

    def add(self, obs: Any, action: np.ndarray, reward: float, next_obs: Any, terminated: bool,
            done: bool) -> None:
        """Store one step (observations as the env returned them; ``done``: the episode ended).

        ``obs`` continues the episode in progress when it equals its newest row (the previous
        ``next_obs``); otherwise it starts a new episode (the old one stays, cut there).
        """
        row = self._row(obs)
        if not (self._open and self._is_newest(row)):
            self._push(row, start=True)
        i = (self._count - 1) % self.capacity
        self._actions[i], self._rewards[i, 0], self._terminated[i, 0] = action, reward, float(terminated)
        self._valid[i] = True
        self._push(self._row(next_obs), start=False)
        self._open = not done

    # ---------------------------------------------------------------- sampling
    def sample(self, batch_size: int) -> SeqBatch:
        """``batch_size`` windows with uniformly drawn train starts (see the module docstring).

        Raises:
            ValueError: No transition stored yet.
        """
        slots = np.flatnonzero(self._valid)
        if len(slots) == 0:
            raise ValueError("cannot sample from a sequence replay without transitions")
        lo, hi = self.live
        n, b0, tl = self.capacity, self.burn_in, self.train_len
        starts = lo + (slots[self._rng.integers(len(slots), size=batch_size)] - lo) % n  # slot -> row id
        ids = starts[:, None] + np.arange(-b0, tl + 1)[None, :]  # (B, S) row ids
        stored = (ids >= lo) & (ids < hi)
        ix = np.clip(ids, lo, hi - 1) % n
        before = np.concatenate([np.zeros((batch_size, 1), bool), stored[:, :-1]], axis=1)
        reset = self._start[ix] | ~before
        train = ix[:, b0:b0 + tl]
        mask = np.cumprod(self._valid[train] & stored[:, b0:b0 + tl], axis=1)
        obs = {k: decode_codes(torch.from_numpy(v[ix])).unsqueeze(2) for k, v in self._frames.items()}
        obs.update({k: torch.from_numpy(v[ix]) for k, v in self._vec.items()})
        out = SeqBatch(obs, torch.from_numpy(reset.astype(np.float32)), torch.from_numpy(self._actions[train]),
                       torch.from_numpy(self._rewards[train]), torch.from_numpy(self._terminated[train]),
                       torch.from_numpy(mask.astype(np.float32))[..., None])
        if self.device.type != "cpu":
            out = SeqBatch({k: v.to(self.device) for k, v in out.obs.items()},
                           *(getattr(out, f).to(self.device) for f in ("reset", "actions", "rewards",
                                                                      "terminated", "mask")))
        return out

    # -------------------------------------------------------------- checkpoint
    def state_dict(self) -> dict[str, Any]:
        """Compact contents (only written rows; depth stays uint8) and the sampler state."""
        rows = min(self._count, self.capacity)
        return {"capacity": self.capacity, "count": self._count, "open": self._open,
                "rng": self._rng.bit_generator.state,
                "arrays": {k: torch.from_numpy(a[:rows].copy()) for k, a in self._arrays().items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output into a buffer of the same layout.

        Raises:
            ValueError: Another capacity, other keys or shapes.
        """
        if state["capacity"] != self.capacity:
            raise ValueError(f"replay capacity mismatch: saved {state['capacity']}, this buffer {self.capacity}")
        arrays = self._arrays()
        if set(state["arrays"]) != set(arrays):
            raise ValueError(f"replay arrays mismatch: saved {sorted(state['arrays'])}, this buffer {sorted(arrays)}")
        for name, dst in arrays.items():
            src = state["arrays"][name].numpy()
            if src.shape[1:] != dst.shape[1:] or len(src) > len(dst):
                raise ValueError(f"replay array {name}: saved shape {tuple(src.shape)} does not fit {dst.shape}")
            dst[: len(src)] = src
        self._count, self._open = int(state["count"]), bool(state["open"])
        self._rng.bit_generator.state = state["rng"]
