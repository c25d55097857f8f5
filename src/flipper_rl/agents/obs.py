"""Observation layout shared by networks, replay and policies.

An :class:`ObsSpec` says, for every observation key, whether it is a *frame
stack* (a 3-D ``(frames, height, width)`` depth Box: stored as uint8 frames,
fed to a convolutional branch) or a *vector* (any other Box: stored as float32,
fed to a dense branch). A plain ``Box`` observation space (Pendulum-v1) becomes
a single vector key named :data:`BOX_KEY`, so every consumer works with dicts.

Depth stacks are quantized with :mod:`flipper_rl.depth_codec` both for replay
and before acting, and decoded by one torch function (:func:`decode_codes`), so
the networks see bit-identical inputs when acting and when training.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
from gymnasium import spaces

from flipper_rl.depth_codec import DEPTH_STEP_M, encode_depth

BOX_KEY = "obs"
"""Key under which a plain Box observation is carried."""
PRIVILEGED_KEY = "privileged"
"""Observation key of the simulator's privileged state (critics only; see :mod:`flipper_rl.sim.privileged`)."""

_STEP = torch.tensor(np.float32(DEPTH_STEP_M))  # 0-dim float32: f32 x f32 multiply, as numpy


@dataclass(frozen=True)
class KeySpec:
    """One observation entry.

    Attributes:
        name: Key in the observation dict (``BOX_KEY`` for a plain Box).
        shape: Shape of one observation of this key (vectors are flattened).
        kind: ``"stack"`` for a depth frame stack, ``"vector"`` otherwise.
    """

    name: str
    shape: tuple[int, ...]
    kind: Literal["stack", "vector"]


@dataclass(frozen=True)
class ObsSpec:
    """Observation layout: the keys in a fixed order and whether the space is a Dict.

    Attributes:
        keys: One :class:`KeySpec` per key, in the space's order.
        is_dict: False when the env's space is a plain Box (key ``BOX_KEY``).
    """

    keys: tuple[KeySpec, ...]
    is_dict: bool

    @classmethod
    def from_space(cls, space: spaces.Space) -> ObsSpec:
        """Build the spec of a gymnasium Box or Dict-of-Box observation space.

        Raises:
            ValueError: For spaces other than Box / Dict of Box, or image-shaped
                Boxes that are not float depth stacks.
        """
        if isinstance(space, spaces.Box):
            return cls((_key_spec(BOX_KEY, space),), is_dict=False)
        if isinstance(space, spaces.Dict):
            specs = []
            for name, sub in space.spaces.items():
                if not isinstance(sub, spaces.Box):
                    raise ValueError(f"observation key {name!r}: only Box entries are supported")
                specs.append(_key_spec(name, sub))
            return cls(tuple(specs), is_dict=True)
        raise ValueError(f"unsupported observation space {space!r}: use Box or Dict of Box")

    @property
    def stack_keys(self) -> tuple[KeySpec, ...]:
        """Frame-stack keys (conv branches, uint8 frames in replay)."""
        return tuple(k for k in self.keys if k.kind == "stack")

    @property
    def vector_keys(self) -> tuple[KeySpec, ...]:
        """Vector keys (dense branches, float32 in replay)."""
        return tuple(k for k in self.keys if k.kind == "vector")

    def without(self, *names: str) -> ObsSpec:
        """The same layout minus the keys ``names`` (e.g. what an actor sees: no privileged state)."""
        return ObsSpec(tuple(k for k in self.keys if k.name not in names), self.is_dict)

    def as_dict(self, obs: Any) -> dict[str, np.ndarray]:
        """The env's observation as a dict keyed like the spec."""
        return dict(obs) if self.is_dict else {BOX_KEY: obs}

    def to_json(self) -> dict[str, Any]:
        """JSON-able form, stored in checkpoints so policies load without an env."""
        return {
            "is_dict": self.is_dict,
            "keys": [{"name": k.name, "shape": list(k.shape), "kind": k.kind} for k in self.keys],
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ObsSpec:
        """Inverse of :meth:`to_json`."""
        keys = tuple(KeySpec(k["name"], tuple(k["shape"]), k["kind"]) for k in data["keys"])
        return cls(keys, bool(data["is_dict"]))


def _key_spec(name: str, box: spaces.Box) -> KeySpec:
    if len(box.shape) == 3:
        if not np.issubdtype(box.dtype, np.floating):
            raise ValueError(f"observation key {name!r}: 3-D Boxes must be float depth in metres")
        return KeySpec(name, tuple(box.shape), "stack")
    return KeySpec(name, (int(np.prod(box.shape)),), "vector")


def decode_codes(codes: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """uint8 depth codes to float32 metres, optionally into a pre-allocated ``out``.

    The same function serves replay sampling and acting, so both produce
    bit-identical inputs (and both equal :func:`flipper_rl.depth_codec.decode_depth`).
    """
    if out is None:
        return codes.to(torch.float32).mul_(_STEP)
    out.copy_(codes)  # also converts the layout when ``out`` is channels_last
    return out.mul_(_STEP)


def obs_to_tensors(spec: ObsSpec, obs: Any, device: str | torch.device = "cpu") -> dict:
    """One env observation to a batch-of-one dict of float tensors for the networks.

    Depth stacks go through encode -> decode (quantized exactly as in replay).
    """
    raw = spec.as_dict(obs)
    out = {}
    for k in spec.keys:
        if k.kind == "stack":
            codes = torch.from_numpy(encode_depth(raw[k.name]))
            out[k.name] = decode_codes(codes).unsqueeze(0).to(device)
        else:
            vec = np.asarray(raw[k.name], dtype=np.float32).reshape(1, -1)
            out[k.name] = torch.from_numpy(vec).to(device)
    return out
