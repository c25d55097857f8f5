"""Safety costs of a step, for constrained RL: 1 where a safety rule is broken, 0 where it holds.

The constrained-MDP view (Altman 1999; Ray, Achiam and Amodei 2019): the reward says what to do, the
costs what must not happen, and a constrained learner keeps the expected sum of costs under a limit
instead of trading it against the reward at a fixed weight. The env reports the terms as
``info["cost_<term>"]`` and their sum as ``info["cost"]`` on every step, whatever the reward:

- ``tip``: the chair tipped over (the episode's flip).
- ``tilt``: the chassis tilted more than ``tilt_limit_deg`` from upright. Stairs and ramps tilt a chair
  by at most 39 deg (the steepest flight of the catalogue); on held-out flights down with a 120 kg
  passenger, every chair that went over passed 45 deg 0.5-1.75 s before it did, and none of the 187
  that did not go over reached 44 deg (``pretrained-passenger``, 200 episodes, 2026-12-24). A light
  chair rears further without going over: ``b-free`` (22 kg) climbing held-out flights reached 46.7 deg
  (``pretrained-finetune``, 20 episodes), so the limit is for a chair with a passenger. The
  force-angle margin held for a second does not separate the two there (the chairs that did not go
  over held it as low as -12 deg), so it is reported (``min_sustained_margin_deg``) but costs nothing.
- ``seat``: the seat more than ``seat_limit_deg`` from level (a passenger slides, or is thrown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from flipper_rl.validation import bounds, validate_fields

COST_TERMS = ("tip", "tilt", "seat")
"""Cost terms, in the order the env reports them as ``info["cost_<term>"]``."""


@dataclass(frozen=True)
class SafetyCosts:
    """The thresholds of the cost terms.

    Attributes:
        tilt_limit_deg: A chassis tilted further than this from upright costs (deg), 0 to 180.
        seat_limit_deg: A seat further than this from level costs (deg), 0 to 90.
    """

    tilt_limit_deg: float = field(default=45.0, metadata=bounds(ge=0.0, le=180.0))
    seat_limit_deg: float = field(default=15.0, metadata=bounds(ge=0.0, le=90.0))

    def __post_init__(self) -> None:
        validate_fields(self)

    def terms(self, flipped: bool, tilt_rad: float, seat_from_level_rad: float) -> dict[str, float]:
        """The step's cost terms.

        Args:
            flipped: The chair tipped over this step.
            tilt_rad: The chassis' tilt from upright (its up axis against the vertical).
            seat_from_level_rad: The seat's pitch from level.
        """
        return {"tip": float(flipped), "tilt": float(tilt_rad > math.radians(self.tilt_limit_deg)),
                "seat": float(abs(seat_from_level_rad) > math.radians(self.seat_limit_deg))}
