"""The names of the privileged vector's entries (:mod:`flipper_rl.sim.privileged` builds the vector).

Apart from the simulator so that what only names entries (a preset's ``actor_privileged_drop``, the command
line's start-up) imports neither NumPy nor MuJoCo.
"""

from __future__ import annotations

from flipper_rl.sim.flipper_topology import PAIR_NAMES, TOPOLOGIES

_POSE = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "vx_mps", "vy_mps", "vz_mps",
         "wx_radps", "wy_radps", "wz_radps")
_TERRAIN = ("rise_m", "tread_m", "num_steps", "friction", "to_top_edge_m", "to_goal_m", "height_above_floor_m")


def privileged_fields(flippers: tuple[str, ...] = PAIR_NAMES) -> tuple[str, ...]:
    """Names of the entries of the privileged vector, in order, for a robot with the flipper servos
    ``flippers`` (their names): each one's angle, then each one's rate."""
    return (*_POSE, *(f"{n}_rad" for n in flippers), *(f"{n}_radps" for n in flippers), *_TERRAIN)


PRIVILEGED_FIELDS = privileged_fields()
"""Names of the entries of the privileged vector of a two-pair robot, in order."""
OBSTACLE_FIELDS = _TERRAIN[:4]
"""The obstacle's own parameters (rise, tread, number of steps, friction). Rise, tread and friction (as a ratio
to the slope) are the axes the held-out split is cut along, so an actor that reads them meets held-out
combinations it has never seen (``NetConfig.actor_privileged_drop``)."""


def privileged_keep(drop: tuple[str, ...], dim: int) -> tuple[int, ...]:
    """Indices of the privileged vector of length ``dim`` that remain once the fields ``drop`` are left out.

    Raises:
        ValueError: A ``dim`` no flipper topology gives, or a name that is not one of its fields.
    """
    by_dim = {len(f): f for f in (privileged_fields(tuple(s.name for s in servos)) for servos in TOPOLOGIES.values())}
    if dim not in by_dim:
        raise ValueError(f"a privileged vector of {dim} entries; allowed: {sorted(by_dim)} (one per flipper topology)")
    names = by_dim[dim]
    bad = [n for n in drop if n not in names]
    if bad:
        raise ValueError(f"privileged field(s) {bad!r}; allowed: {list(names)}")
    return tuple(i for i, n in enumerate(names) if n not in drop)
