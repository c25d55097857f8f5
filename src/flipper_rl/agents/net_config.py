"""The architecture settings of every network an agent builds (:class:`NetConfig`).

Kept apart from the modules (:mod:`flipper_rl.agents.networks`) so that a config can be read,
validated and saved without building a network.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from flipper_rl.validation import bounds, validate_fields

NETS = ("2d", "3d")
"""Conv-branch variants."""


@dataclass
class NetConfig:
    """Architecture of every network an agent builds (the one place it is chosen and validated).

    The defaults are the paper's layout sized for 34x34 depth on a 2-core CPU (the docstring of
    :mod:`flipper_rl.agents.networks`).
    """

    net: Literal["2d", "3d"] = "2d"
    """Conv branches: ``2d`` (frames as channels) or ``3d`` (time kept to the dense layers)."""
    conv_filters: tuple[int, ...] = field(default=(16, 32), metadata=bounds(ge=1, le=256, min_len=1, max_len=4))
    """Filters of each conv layer (stride 2; kernels 4, then 3). A 34x34 input takes at most 4
    layers (34 -> 16 -> 7 -> 3 -> 1)."""
    vector_dim: int = field(default=64, metadata=bounds(ge=1, le=4096))
    """Width of the dense branches for IMU / proprio / Box observations and the action."""
    hidden: tuple[int, ...] = field(default=(256, 256, 128), metadata=bounds(ge=1, le=4096, min_len=1, max_len=6))
    """Widths of the dense LeakyReLU layers after the branches are concatenated."""
    leaky_slope: float = field(default=0.01, metadata=bounds(ge=0, le=1))
    """Negative slope of every LeakyReLU."""
    critic_depth: bool = True
    """Critics read the depth stacks. False: critics read only the vector entries; with an asymmetric
    critic the privileged state (which holds the flight's geometry) then stands in for the cameras,
    and the critic is a small MLP (much cheaper to train on a CPU)."""

    actor_privileged: bool = False
    """The actor reads the privileged state and the vector entries, not the depth stacks: a small MLP,
    the RL teacher of teacher-student training (``distil``). Such a policy runs only in the simulator
    (the env made with ``privileged=True``); the deployable actor (False) never sees the privileged state."""

    actor_privileged_drop: tuple[str, ...] = ()
    """Privileged fields a privileged actor does not read (names of
    :func:`~flipper_rl.sim.privileged.privileged_fields`, for example ``OBSTACLE_FIELDS``: the rise,
    tread, steps and friction over which held-out terrain is split). The critics still read them all."""

    twin_shared_encoder: bool = False
    """Twin critics (TD3, SAC) share one encoder, trained by both critics' losses, and encode each
    batch once (Stable-Baselines3's and DrQ-v2's layout). False: each critic has its own encoder,
    as in the TD3 paper (twice the encoder work per update)."""

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.actor_privileged_drop and not self.actor_privileged:
            raise ValueError(f"actor_privileged_drop={self.actor_privileged_drop!r} without actor_privileged; "
                             "allowed: () unless the actor reads the privileged state")

    def to_json(self) -> dict[str, Any]:
        """JSON-able dict (tuples become lists)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> NetConfig:
        """Inverse of :meth:`to_json` (reads only the architecture fields of ``data``)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items() if k in names})
