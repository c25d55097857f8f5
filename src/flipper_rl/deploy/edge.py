"""An edge governor on what a robot has: the front depth camera, the IMU's pitch and the belts' odometry.

It caps the belt speed over the top edge of a drop (a flight down, a steep ramp down) reached across
level ground, from ``slow_before_m`` before the chassis centre reaches the edge to ``slow_after_m`` past
it (0.2 and 0.4 m: of the zones tried on development courses, docs/guard.md, the one that kept the most
of the chairs upright for the least time lost). Why (docs/carry-mixed.md): the camera students' tip-overs
with a driver were nose first at the top edge of a flight down reached across a landing at 0.66-0.97 of
the belt speed; the privileged teacher slows there, and a chair held at the slowest belt speed from 0.5 m
before the edge to 0.5 m past it reached the goal on 6 of those 8 courses. Measured on fresh courses it
does not make the chair safer (13 tip-overs in 1,000 against 14 without it, docs/guard.md): an option,
not part of any shipped figure.

Each control step, with the chassis level (the IMU's pitch within ``level_deg``; on a flight the view
is of the flight itself), it looks for the edge in the front camera's newest frame: every pixel's depth
is put back into a level frame at the camera (the mount's tilt and the chassis' pitch), and in each
column, over the band the chair will drive over (the points within ``band_m`` of its centre line: past a
course's side the floor drops too), read from the nearest row outwards, the edge lies at the
farthest ground point (within ``ground_tol_m`` of the floor the chair stands on) before the first point
more than ``drop_m`` below it, where the fall between the two is steeper than ``min_slope_deg`` (a
gentle ramp down is no edge). Half the columns whose band reaches that far must agree (their median is
the edge). Between views it carries the edge along by dead reckoning: the distance the belts were commanded to run (a
robot's track encoders), so that an edge that left the camera's view (for a camera 0.6 m up, tilted 20
deg down, 1.1 m before the centre reaches it) is still where it was. An edge seen before that should be
in view and is not was a misreading: it is forgotten.

Conventions: the camera looks along the chassis' forward axis; image row 0 is the top; pitch > 0 is
nose up (as :mod:`flipper_rl.deploy.guard`). Distances are along the chassis' heading from its centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flipper_rl.validation import setting, validate_fields


@dataclass(frozen=True)
class EdgeConfig:
    """Where the governor slows the belts, and what it calls an edge."""

    slow_before_m: float = setting(0.2, ge=0.0, le=5.0)
    """It slows once the chassis centre is this close to an edge ahead (m)..."""
    slow_after_m: float = setting(0.4, ge=0.0, le=5.0)
    """...until the centre is this far past it (m)."""
    slow_fraction: float = setting(0.25, ge=0.0, le=1.0)
    """Belt speed there, as a fraction of the chair's belt speed (0.25: the slowest the speed lever gives)."""
    drop_m: float = setting(0.08, gt=0.0, le=2.0)
    """A point this far below the floor the chair stands on is past an edge (m; a flight's rise is 0.12-0.20)."""
    ground_tol_m: float = setting(0.04, gt=0.0, le=1.0)
    """A point within this of that floor is floor (m)."""
    min_slope_deg: float = setting(20.0, ge=0.0, lt=90.0)
    """A drop counts only as steep as this, from the last floor point to the first one below it (deg): the
    flights and the steeper ramps, not a gentle ramp down (ramps here are 5-30 deg)."""
    level_deg: float = setting(8.0, ge=0.0, le=45.0)
    """It looks for edges only while the IMU's pitch is within this of level (deg)."""
    band_m: float = setting(0.3, gt=0.0, le=5.0)
    """Half-width of the band ahead it looks at (m either side of the centre line: the tracks' span)."""
    min_columns: float = setting(0.5, gt=0.0, le=1.0)
    """Share of the columns whose band reaches as far as the edge that must see it."""

    def __post_init__(self) -> None:
        validate_fields(self)


@dataclass(frozen=True)
class EdgeCamera:
    """The front camera as the governor needs it: its grid, field of view and mount.

    Attributes:
        width_px, height_px, hfov_deg, vfov_deg: The depth image's grid and field of view (a pinhole
            z-depth camera, the principal point at the centre: the policy's grid in the export contract).
        forward_m: The camera's distance ahead of the chassis centre (m).
        height_m: Its height above the floor with the chassis level on it (m).
        tilt_down_deg: Its optical axis below the chassis' forward axis (deg).
    """

    width_px: int = setting(34, ge=1, le=4096)
    height_px: int = setting(34, ge=1, le=4096)
    hfov_deg: float = setting(57.0, gt=0, lt=180)
    vfov_deg: float = setting(43.0, gt=0, lt=180)
    forward_m: float = setting(0.42, ge=-10, le=10)
    height_m: float = setting(0.6, gt=0, le=10)
    tilt_down_deg: float = setting(20.0, ge=-90, le=90)

    def __post_init__(self) -> None:
        validate_fields(self)


class EdgeGovernor:
    """The governor for one episode (module docstring); :meth:`reset` between episodes.

    Attributes:
        edge_m: The edge ahead it is tracking (m from the chassis centre; < 0: passed), or None.
        slowed_steps: Control steps it capped the belts this episode.
    """

    def __init__(self, config: EdgeConfig, camera: EdgeCamera) -> None:
        self.config, self.camera = config, camera
        c = camera
        # per pixel: the ray's right and up components per metre of z-depth (row 0 the top)
        self._right = np.tan(math.radians(c.hfov_deg) / 2) * (2 * (np.arange(c.width_px) + 0.5) / c.width_px - 1)
        self._up = np.tan(math.radians(c.vfov_deg) / 2) * (1 - 2 * (np.arange(c.height_px) + 0.5) / c.height_px)
        self.reset()

    def reset(self) -> None:
        self.edge_m: float | None = None
        self.slowed_steps = 0

    def _points(self, depth_m: np.ndarray, pitch_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each pixel's (forward from the chassis centre, height above the floor, lateral) in a level frame."""
        a = math.radians(self.camera.tilt_down_deg) - pitch_rad  # the optical axis below the horizon
        z = depth_m
        up_cam = self._up[:, None] * z
        forward = z * math.cos(a) + up_cam * math.sin(a) + self.camera.forward_m
        height = self.camera.height_m - z * math.sin(a) + up_cam * math.cos(a)
        lateral = self._right[None, :] * z
        return forward, height, lateral

    def see(self, depth_m: np.ndarray, pitch_rad: float) -> float | None:
        """The edge this frame shows (m ahead of the chassis centre), None where it shows none, or -inf where
        the nearest floor it sees is already below the chair's (the edge is nearer than its view).

        Raises:
            ValueError: ``depth_m`` is not the camera's ``(height_px, width_px)`` grid.
        """
        depth_m = np.asarray(depth_m, dtype=np.float64)
        if depth_m.shape != (self.camera.height_px, self.camera.width_px):
            raise ValueError(f"depth_m has shape {depth_m.shape}; allowed: (height_px, width_px) = "
                             f"{(self.camera.height_px, self.camera.width_px)}")
        cfg = self.config
        forward, height, lateral = self._points(depth_m, pitch_rad)
        # only the points of the band the tracks will run over: past the course's side the floor drops too
        valid = np.isfinite(depth_m) & (depth_m > 0) & (np.abs(lateral) <= cfg.band_m)
        ground = valid & (np.abs(height) <= cfg.ground_tol_m)
        low = valid & (height < -cfg.drop_m)
        # rows from the nearest (the image's bottom) outwards; per column the first point below the floor,
        # and the last floor point before it
        low, ground, valid = low[::-1], ground[::-1], valid[::-1]
        forward, height = forward[::-1], height[::-1]
        rows = np.arange(depth_m.shape[0])[:, None]
        first_low = np.where(low.any(axis=0), low.argmax(axis=0), depth_m.shape[0])
        last_ground = np.where(ground & (rows < first_low[None, :]), rows, -1).max(axis=0)
        in_band = valid.any(axis=0)
        found = in_band & (first_low < depth_m.shape[0]) & (last_ground >= 0)
        # steep enough to be an edge: from the last floor point to the first one below, a gentle ramp is not
        every = np.arange(depth_m.shape[1])
        low_at, ground_at = np.minimum(first_low, depth_m.shape[0] - 1), np.maximum(last_ground, 0)
        run = np.maximum(forward[low_at, every] - forward[ground_at, every], 1e-9)
        fall = height[ground_at, every] - height[low_at, every]
        found &= fall >= run * math.tan(math.radians(cfg.min_slope_deg))
        bands = in_band.sum()
        if bands == 0:
            return None
        if found.any():
            cols = np.flatnonzero(found)
            edge = float(np.median(forward[last_ground[cols], cols]))
            # of the columns whose band reaches that far (a column at the image's side leaves the band
            # nearer), the share that see it
            reach = (np.where(valid, forward, -np.inf).max(axis=0) >= edge) & in_band
            if found.sum() >= cfg.min_columns * reach.sum():
                return edge
        # the nearest point already below the floor: the edge is nearer than the camera sees
        # (steeply: the fall to the nearest point, over its distance from the camera's own forward offset, the
        # farthest back such an edge can lie with the chassis still level, must be steeper than min_slope_deg)
        nearest = np.where(valid, rows, depth_m.shape[0]).min(axis=0)
        below = in_band & (nearest < depth_m.shape[0]) & (first_low == nearest)
        near_at = np.minimum(nearest, depth_m.shape[0] - 1)
        run = np.maximum(forward[near_at, every] - self.camera.forward_m, 1e-9)
        below &= -height[near_at, every] >= run * math.tan(math.radians(cfg.min_slope_deg))
        if below.sum() >= cfg.min_columns * bands:
            return -math.inf
        return None

    def nearest_view_m(self, pitch_rad: float) -> float:
        """How far ahead of the chassis centre the camera's lowest ray meets level floor (m; inf: never)."""
        a = math.radians(self.camera.tilt_down_deg) - pitch_rad + math.atan(-self._up[-1])  # the bottom row's ray
        return math.inf if a <= 0 else self.camera.height_m / math.tan(a) + self.camera.forward_m

    def step(self, depth_m: np.ndarray, pitch_rad: float, travelled_m: float) -> float:
        """One control step: the belt-speed cap (a fraction of the chair's belt speed; 1: no cap).

        Args:
            depth_m: The front camera's newest frame (m, 0 = no reading).
            pitch_rad: The chassis' pitch from the IMU (> 0 nose up).
            travelled_m: How far the belts were commanded to run since the last step (m, < 0 backwards).
        """
        cfg = self.config
        if self.edge_m is not None:
            self.edge_m -= travelled_m
            if self.edge_m < -cfg.slow_after_m:
                self.edge_m = None
        if abs(pitch_rad) <= math.radians(cfg.level_deg):
            seen = self.see(depth_m, pitch_rad)
            if seen == -math.inf:  # nearer than the view: where the view starts, unless it is known nearer
                near = self.nearest_view_m(pitch_rad)
                self.edge_m = near if self.edge_m is None else min(self.edge_m, near)
            elif seen is not None:
                self.edge_m = seen
            elif self.edge_m is not None and self.edge_m > self.nearest_view_m(pitch_rad) + cfg.slow_before_m:
                self.edge_m = None  # it should be in view, well clear of the image's edge, and is not
        if self.edge_m is not None and -cfg.slow_after_m <= self.edge_m <= cfg.slow_before_m:
            self.slowed_steps += 1
            return cfg.slow_fraction
        return 1.0
