"""Replay memory that stores every depth frame once, as uint8 (the full account: docs/replay.md).

Consecutive observations of a frame-stacking env share all but one frame, so every camera has a
ring of uint8 frames (depth codec, 17.6 mm steps) and each transition holds only the frame slots of
its two stacks (``T`` int32 each); stacks are gathered back at sampling with torch index ops.
Reuse is *verified*, not assumed: a stack is linked to the previous one only when its frames equal
the stored ones, so any observation sequence is reproduced bit-exactly (just less compactly).
Each :meth:`ReplayBuffer.add` names its ``stream`` (the env of a vectorised run), and "the previous
one" is that stream's previous transition. Vector keys are stored as float32. Sampling fills
pre-allocated float tensors (depth in metres, optionally channels_last; overwritten by the next
:meth:`ReplayBuffer.sample`) and returns ``terminated`` (never ``truncated``) as the bootstrapping
mask. With ``n_step > 1`` each step also records its stream's successor, and a sample reads its
window forward along those links (:mod:`flipper_rl.agents.nstep`); ``n_step = 1`` samples and stores
exactly what it always did. The frame ring holds ``capacity * 17/16`` frames (+ a few): about
2.6 kB per flipper transition, 115 MB for 45000.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from flipper_rl.agents.batch import Batch, batch_to, empty_batch
from flipper_rl.agents.nstep import links_from_episode_ends, nstep_window
from flipper_rl.agents.obs import ObsSpec, decode_codes
from flipper_rl.depth_codec import encode_depth


class ReplayBuffer:
    """Uniform replay of ``capacity`` transitions with frame-deduplicated depth.

    Args:
        spec: Observation layout.
        action_dim: Number of action components.
        capacity: Maximum number of transitions kept (oldest dropped first).
        seed: Seed of the sampler's own torch Generator.
        memory_format: Layout of sampled depth batches (channels_last for 2-D nets).
        frame_capacity: Frames kept per camera (default ``capacity * 17/16 + 2T + 2``).
        device: Device the batches are returned on.
        n_step: Steps per sampled return (1: one-step transitions).
        gamma: Discount of the n-step reward sums (only read when ``n_step > 1``).
    """

    def __init__(self, spec: ObsSpec, action_dim: int, capacity: int, seed: int = 0,
                 memory_format: torch.memory_format = torch.contiguous_format,
                 frame_capacity: int | None = None, device: str | torch.device = "cpu",
                 n_step: int = 1, gamma: float = 0.99) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        if n_step < 1:
            raise ValueError(f"replay n_step must be >= 1, got {n_step}")
        self.n_step, self.gamma = int(n_step), float(gamma)
        stacks = spec.stack_keys
        lengths = {k.shape[0] for k in stacks}
        if len(lengths) > 1:
            raise ValueError(f"all frame stacks must have the same length, got {sorted(lengths)}")
        self.spec, self.action_dim, self.capacity = spec, action_dim, capacity
        self.memory_format, self.device = memory_format, torch.device(device)
        self.T = lengths.pop() if stacks else 0
        default_fcap = capacity + capacity // 16 + 2 * self.T + 2
        self.frame_capacity = (frame_capacity or default_fcap) if stacks else 0
        if stacks and self.frame_capacity < 2 * self.T + 2:
            raise ValueError(f"frame_capacity must be >= {2 * self.T + 2}")
        n, fc = capacity, self.frame_capacity
        self._frames = {k.name: np.zeros((fc, *k.shape[1:]), np.uint8) for k in stacks}
        self._obs_ix = np.zeros((n, self.T), np.int32)
        self._next_ix = np.zeros((n, self.T), np.int32)
        self._first_uid = np.zeros(n if self.T else 0, np.int64)  # eviction by frame age
        self._vec = {k.name: np.zeros((n, k.shape[0]), np.float32) for k in spec.vector_keys}
        self._next_vec = {k: np.zeros_like(v) for k, v in self._vec.items()}
        self._actions = np.zeros((n, action_dim), np.float32)
        self._rewards = np.zeros((n, 1), np.float32)
        self._terminated = np.zeros((n, 1), np.float32)
        # successor links (the stream's next id, -1: none): only n-step windows need them (n_step = 1 keeps
        # the old layout)
        self._succ = np.full((n, 1), -1, np.int64) if self.n_step > 1 else None
        self._count = 0  # transitions ever added
        self._start = 0  # id of the oldest live transition
        self._fcount = 0  # frames ever stored (frame id = position in that sequence)
        self._open: dict[int, list[int]] = {}  # per stream mid-episode: frame ids of its last next_obs
        self._last: dict[int, int] = {}  # per stream mid-episode: id of its last transition
        self._gen = torch.Generator().manual_seed(int(seed))
        # torch views sharing the numpy storage: made once, used by index_select
        self._tv = {name: torch.from_numpy(a) for name, a in self._arrays().items()}
        self._batches: dict[int, tuple[Batch, dict[str, Any]]] = {}

    # ----------------------------------------------------------------- storage
    @property
    def size(self) -> int:
        """Number of transitions currently stored."""
        return self._count - self._start

    def __len__(self) -> int:
        return self.size

    def _arrays(self) -> dict[str, np.ndarray]:
        out = {f"frames/{k}": v for k, v in self._frames.items()}
        out.update({f"vec/{k}": v for k, v in self._vec.items()})
        out.update({f"next_vec/{k}": v for k, v in self._next_vec.items()})
        for name in ("obs_ix", "next_ix", "first_uid", "actions", "rewards", "terminated"):
            out[name] = getattr(self, "_" + name)
        if self._succ is not None:
            out["succ"] = self._succ
        return out

    @property
    def nbytes(self) -> int:
        """Bytes of all storage arrays."""
        return int(sum(a.nbytes for a in self._arrays().values()))

    @property
    def bytes_per_transition(self) -> float:
        """Storage bytes per transition of capacity."""
        return self.nbytes / self.capacity

    def add(self, obs: Any, action: np.ndarray, reward: float, next_obs: Any,
            terminated: bool, truncated: bool, stream: int = 0, first: bool = False) -> None:
        """Store one transition (observations as the env returned them).

        ``truncated`` only closes the episode: such transitions still bootstrap. ``stream``: which
        env of a vectorised run it comes from (its episodes continue from that stream's last add).
        ``first``: it starts an episode, so that the stream's episode in progress, if any (cut by
        a resume), is not continued.
        """
        obs_d, next_d = self.spec.as_dict(obs), self.spec.as_dict(next_obs)
        i, ended = self._count % self.capacity, bool(terminated or truncated)
        if first:
            self._open.pop(stream, None)
            self._last.pop(stream, None)
        if self.T:
            obs_ids = self._stack_ids(self._codes(obs_d), self._open.get(stream))
            next_ids = self._stack_ids(self._codes(next_d), obs_ids)
            # the slot we are about to overwrite must leave the live window first
            if self.size == self.capacity:
                self._start += 1
            self._obs_ix[i] = np.asarray(obs_ids) % self.frame_capacity
            self._next_ix[i] = np.asarray(next_ids) % self.frame_capacity
            self._first_uid[i] = min(obs_ids + next_ids)
            if ended:
                self._open.pop(stream, None)
            else:
                self._open[stream] = next_ids
        elif self.size == self.capacity:
            self._start += 1
        if self._succ is not None:
            self._succ[i, 0] = -1
            prev = self._last.pop(stream, None)
            if prev is not None and prev >= self._start:  # an evicted step's slot holds another step now
                self._succ[prev % self.capacity, 0] = self._count
            if not ended:
                self._last[stream] = self._count
        for k in self._vec:
            self._vec[k][i] = np.asarray(obs_d[k], np.float32).reshape(-1)
            self._next_vec[k][i] = np.asarray(next_d[k], np.float32).reshape(-1)
        self._actions[i] = action
        self._rewards[i, 0] = reward
        self._terminated[i, 0] = float(terminated)
        self._count += 1

    def _codes(self, obs: dict[str, Any]) -> dict[str, np.ndarray]:
        return {k: encode_depth(obs[k]) for k in self._frames}

    def _frames_equal(self, codes: dict[str, np.ndarray], ids: list[int], lo: int, hi: int) -> bool:
        slots = np.asarray(ids) % self.frame_capacity
        return all(np.array_equal(self._frames[k][slots], codes[k][lo:hi]) for k in codes)

    def _stack_ids(self, codes: dict[str, np.ndarray], prev: list[int] | None) -> list[int]:
        """Frame ids holding this stack, reusing ``prev``'s frames where they match."""
        if prev is not None:
            if self._frames_equal(codes, prev, 0, self.T):
                return prev  # the same stack again (obs_t == next_obs_{t-1})
            if self._frames_equal(codes, prev[1:], 0, self.T - 1):
                return prev[1:] + [self._push(codes, self.T - 1)]  # shifted by one frame
        ids: list[int] = []
        for t in range(self.T):
            repeat = t > 0 and all(np.array_equal(c[t], c[t - 1]) for c in codes.values())
            ids.append(ids[-1] if repeat else self._push(codes, t))
        return ids

    def _push(self, codes: dict[str, np.ndarray], t: int) -> int:
        uid = self._fcount
        overwritten = uid - self.frame_capacity
        # drop the oldest transitions still pointing at the frame we overwrite
        while self.size > 0 and self._first_uid[self._start % self.capacity] <= overwritten:
            self._start += 1
        slot = uid % self.frame_capacity
        for k, c in codes.items():
            self._frames[k][slot] = c[t]
        self._fcount += 1
        return uid

    # ---------------------------------------------------------------- sampling
    def _buffers(self, b: int) -> tuple[Batch, dict[str, Any]]:
        """Pre-allocated batch tensors for batch size ``b`` (made once per size)."""
        if b not in self._batches:
            batch = empty_batch(self.spec, b, self.action_dim, self.memory_format, self.n_step > 1)
            scratch = {
                "idx": torch.empty(b, dtype=torch.int64),
                "last": torch.empty(b, dtype=torch.int64),  # slot of each n-step window's last step
                "ix": torch.empty((b, self.T), dtype=torch.int32),
                "u8": {k: torch.empty((b * self.T, *v.shape[1:]), dtype=torch.uint8)
                       for k, v in self._frames.items()},
                "f32": {k: torch.empty((b, self.T, *v.shape[1:]))
                        for k, v in self._frames.items()},
            }
            self._batches[b] = (batch, scratch)
        return self._batches[b]

    def sample(self, batch_size: int) -> Batch:
        """Uniformly sample ``batch_size`` transitions (with replacement), as n-step windows if set.

        Returns:
            A :class:`Batch`; its tensors are reused by the next call.
        """
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        batch, s = self._buffers(batch_size)
        idx = s["idx"]
        torch.randint(self.size, (batch_size,), generator=self._gen, out=idx)
        idx.add_(self._start)  # transition ids
        last = idx  # the step whose next_obs and terminated the sample bootstraps from
        if self.n_step > 1:
            slots, reward, discount = nstep_window(idx.numpy(), self.n_step, self.gamma, self._rewards,
                                                   self._succ)
            last = s["last"]
            last.copy_(torch.from_numpy(slots))
            batch.rewards.copy_(torch.from_numpy(reward)[:, None])
            batch.discount.copy_(torch.from_numpy(discount)[:, None])
        idx.remainder_(self.capacity)
        tv = self._tv
        for table, rows, dst in (("obs_ix", idx, batch.obs), ("next_ix", last, batch.next_obs)):
            if self.T:
                torch.index_select(tv[table], 0, rows, out=s["ix"])
                flat = s["ix"].view(-1)
                for k in self._frames:
                    torch.index_select(tv[f"frames/{k}"], 0, flat, out=s["u8"][k])
                    codes = s["u8"][k].view(dst[k].shape)
                    if self.memory_format == torch.contiguous_format:
                        decode_codes(codes, out=dst[k])
                    else:  # decode contiguous, then one float relayout: ~30 % faster
                        dst[k].copy_(decode_codes(codes, out=s["f32"][k]))
        for k in self._vec:
            torch.index_select(tv[f"vec/{k}"], 0, idx, out=batch.obs[k])
            torch.index_select(tv[f"next_vec/{k}"], 0, last, out=batch.next_obs[k])
        torch.index_select(tv["actions"], 0, idx, out=batch.actions)
        if self.n_step == 1:
            torch.index_select(tv["rewards"], 0, idx, out=batch.rewards)
        torch.index_select(tv["terminated"], 0, last, out=batch.terminated)
        if self.device.type != "cpu":
            return batch_to(batch, self.device)
        return batch

    # -------------------------------------------------------------- checkpoint
    def state_dict(self) -> dict[str, Any]:
        """Compact contents (only filled slots; depth stays uint8) and sampler state."""
        n = min(self._count, self.capacity)
        nf = min(self._fcount, self.frame_capacity)
        arrays = {}
        for name, a in self._arrays().items():
            rows = nf if name.startswith("frames/") else n
            arrays[name] = torch.from_numpy(a if rows == len(a) else a[:rows].copy())
        return {
            "capacity": self.capacity, "frame_capacity": self.frame_capacity, "T": self.T,
            "count": self._count, "start": self._start, "fcount": self._fcount,
            "open": dict(self._open), "last": dict(self._last), "generator": self._gen.get_state(),
            "arrays": arrays,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output into a buffer built with the same layout.

        Episodes in progress go on (a stream's next add continues it unless it is ``first``). A
        checkpoint from before streams (one ``open`` tail, ``ended`` flags) loads as one stream.

        Raises:
            ValueError: If capacities, keys or shapes differ.
        """
        for name in ("capacity", "frame_capacity", "T"):
            if state[name] != getattr(self, name):
                raise ValueError(f"replay {name} mismatch: saved {state[name]}, "
                                 f"this buffer {getattr(self, name)}")
        arrays = self._arrays()
        if "ended" in state["arrays"] and "succ" in arrays:
            state = links_from_episode_ends(state, self.capacity)
        if set(state["arrays"]) != set(arrays):
            raise ValueError(f"replay arrays mismatch: saved {sorted(state['arrays'])}, "
                             f"this buffer {sorted(arrays)}")
        for name, dst in arrays.items():
            src = state["arrays"][name].numpy()
            if src.shape[1:] != dst.shape[1:] or len(src) > len(dst):
                raise ValueError(f"replay array {name}: saved shape {tuple(src.shape)} does "
                                 f"not fit {dst.shape}")
            dst[: len(src)] = src  # in place: the torch views stay valid
        self._count, self._start, self._fcount = state["count"], state["start"], state["fcount"]
        tails = state["open"]  # before streams: one env's tail (a list) or None
        self._open = dict(tails) if isinstance(tails, dict) else ({} if tails is None else {0: list(tails)})
        self._last = {int(k): int(v) for k, v in state.get("last", {}).items()}
        self._gen.set_state(state["generator"])
