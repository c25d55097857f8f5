"""The tip-over guard inside the on-robot runtime: it reads the step's IMU, braces and backs the chair off a
climb it tips backwards on, refuses that climb until reset, and leaves every other step as it was."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flipper_rl.deploy import Runtime, RuntimeConfig
from flipper_rl.deploy.guard import GuardConfig

GOOD = np.full((34, 34), 2.0, np.float32)
G = 9.81
CLIMB_GUARD = GuardConfig(engage_down_deg=90.0, reverse_fraction=0.5, refuse_climb=True)


def _step(rt: Runtime, t: float, pitch_deg: float, rate_deg_s: float = 0.0):
    """Every sensor at time ``t``: the IMU of a chassis at ``pitch_deg`` (nose up > 0) turning at ``rate_deg_s``."""
    p = math.radians(pitch_deg)
    for side in ("front", "back"):
        rt.depth(side, GOOD, t)
    rt.imu(t, [0.0, -math.radians(rate_deg_s), 0.0], [G * math.sin(p), 0.0, G * math.cos(p)])
    rt.joints(t, 0.1, -0.1)
    return rt.step(t)


def _climb(rt: Runtime) -> list:
    """Level, then a climb that rears up past 45 deg, then level again for 4 s."""
    pitches = [0.0] * 4 + [20.0, 30.0, 38.0, 44.0, 50.0, 40.0, 25.0, 10.0] + [0.0] * 16
    rates = [0.0] * 4 + [40.0, 40.0, 32.0, 24.0, 24.0, -40.0, -60.0, -60.0] + [0.0] * 16
    return [_step(rt, 0.25 * i, p, r) for i, (p, r) in enumerate(zip(pitches, rates, strict=True))]


def test_the_guard_backs_the_chair_off_then_refuses_the_climb_until_reset(exported_levers):
    _, model, _ = exported_levers
    plain = _climb(Runtime(model))
    rt = Runtime(model, config=RuntimeConfig(guard=CLIMB_GUARD))
    guarded = _climb(rt)
    speed = list(guarded[0].names).index("belt_speed")
    fastest = max(c.command[speed] for c in plain)
    assert all(c.belt_scale == 1.0 and c.drive for c in plain)
    assert [c.command.tolist() for c in guarded[:4]] == [c.command.tolist() for c in plain[:4]]  # level: untouched
    backing = [c for c in guarded if c.belt_scale < 0]
    assert backing and all(c.belt_scale == -0.5 and c.drive and c.status == "ok" for c in backing)
    assert all(c.command[1] == pytest.approx(rt.limits[0][1]) for c in backing)  # rear pair braced, tips down
    assert all(c.command[speed] >= fastest - 1e-6 for c in backing)  # the belt driver runs -0.5 x the fastest
    assert guarded[-1].belt_scale == 0.0 and not guarded[-1].drive and "refused" in guarded[-1].reason
    rt.reset()
    assert _step(rt, 0.0, 0.0).drive  # a new episode drives again


def test_a_guard_setting_of_the_wrong_kind_is_refused_by_name():
    with pytest.raises(ValueError, match="guard"):
        RuntimeConfig(guard={"engage_deg": 45})
