"""Stair terrain details pinned by mutation testing (``scripts/mutation.py terrain``)."""

from __future__ import annotations

import math

import pytest

from flipper_rl.sim.terrain.base import Feature
from flipper_rl.sim.terrain.stairs import StairSpec, stairs_mjcf


def test_a_flight_is_one_climbing_feature_from_the_first_riser_to_the_top_edge():
    s = StairSpec(num_steps=4, rise_m=0.15, tread_m=0.3)
    (f,) = s.features()
    assert f == Feature(up=True, x_start=s.first_riser_x, x_end=s.top_edge_x,
                        slope_rad=math.atan2(0.15, 0.3), rise_m=0.15, tread_m=0.3, num_steps=4)
    assert s.goal_height_m == pytest.approx(0.6) and s.start_height_m == 0.0 and s.kind == "stairs-up"
    assert s.mjcf() == stairs_mjcf(s)
