"""A named terrain of the catalogue (:class:`TerrainEntry`) and the three random names of a kind.

Kept apart from :mod:`flipper_rl.sim.terrain.catalogue` so that each kind's module can name its own
presets and random terrains (:mod:`flipper_rl.sim.terrain.angled`, :mod:`flipper_rl.sim.terrain.one_side`)
without importing the catalogue that lists them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class TerrainEntry:
    """One named terrain.

    Attributes:
        kind: A terrain kind (``stairs-up``, ``side-step``, ...) or a mixture of kinds (``multi``, ...).
        description: One line for ``flipper-rl terrains``.
        spec: The fixed terrain of a preset (None for a random one).
        draw: ``draw(rng, split)`` for a random one (None for a preset).
        split: ``"all"`` / ``"train"`` / ``"heldout"`` for a random one, None for a preset.
    """

    kind: str
    description: str
    spec: Any = None
    draw: Callable | None = None
    split: str | None = None

    @property
    def random(self) -> bool:
        return self.draw is not None

    def sample(self, rng: np.random.Generator, distribution=None):
        """The terrain of one episode (every draw from ``rng``); ``distribution``: a user's
        :class:`~flipper_rl.sim.terrain.stairs.StairDistribution` (stairs-up kinds only)."""
        if self.spec is not None:
            return self.spec
        if distribution is not None:
            return distribution.sample(rng)
        return self.draw(rng, self.split)

    def to_json(self) -> dict:
        return {"kind": self.kind, "random": self.random, "split": self.split, "description": self.description}


def random_entries(prefix: str, kind: str, what: str, draw: Callable) -> dict[str, TerrainEntry]:
    """The random terrains ``<prefix>random``, ``<prefix>train`` and ``<prefix>heldout`` of ``kind``
    (every split, then one colour of its checkerboard each), all drawn by ``draw(rng, split)``."""
    return {
        f"{prefix}random": TerrainEntry(kind, f"random {what} (every split)", draw=draw, split="all"),
        f"{prefix}train": TerrainEntry(kind, f"random {what}, training half of the split", draw=draw, split="train"),
        f"{prefix}heldout": TerrainEntry(kind, f"random {what}, held-out half (never trained on)", draw=draw,
                                         split="heldout"),
    }
