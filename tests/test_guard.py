"""The tip-over guard: when it takes over, which way it braces, when it hands back, and what it never does."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from flipper_rl.deploy.guard import GuardConfig, TipGuard

G = 9.81
LIMIT = math.radians(90)


def reading(pitch_deg: float, rate_deg_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Gyro and specific force of a chassis at ``pitch_deg`` (nose up > 0) turning at ``rate_deg_s``."""
    p = math.radians(pitch_deg)
    return np.array([0.0, -math.radians(rate_deg_s), 0.0]), np.array([G * math.sin(p), 0.0, G * math.cos(p)])


def settle(guard: TipGuard, pitch_deg: float, steps: int = 40) -> None:
    for _ in range(steps):
        guard.step(*reading(pitch_deg), np.zeros(2))


def test_a_still_chair_on_a_flight_is_left_alone():
    guard = TipGuard(GuardConfig(), LIMIT, 0.25)
    for pitch in (-39.0, 0.0, 39.0):  # the steepest flights of the catalogue, down and up
        guard.reset()
        settle(guard, pitch)
        d = guard.step(*reading(pitch), np.array([0.3, -0.2]))
        assert not d.active and d.flippers_rad == (0.3, -0.2) and d.drive
        assert d.pitch_deg == pytest.approx(pitch, abs=0.5)


@pytest.mark.parametrize(("sign", "braced"), [(-1, 0), (1, 1)])
def test_tipping_braces_the_pair_it_tips_towards(sign, braced):
    """Nose-down: the front pair's tips go down ahead; nose-up (over the back): the rear pair's behind."""
    guard = TipGuard(GuardConfig(engage_deg=45.0, horizon_s=0.25), LIMIT, 0.25)
    settle(guard, sign * 35.0)
    d = guard.step(*reading(sign * 48.0, sign * 60.0), np.array([0.2, 0.2]))
    assert d.active and guard.interventions == 1
    assert d.flippers_rad[braced] == -LIMIT and d.flippers_rad[1 - braced] == 0.2


def test_it_hands_back_after_the_chair_is_calm_for_hold_s():
    cfg = GuardConfig(engage_deg=45.0, release_deg=15.0, hold_s=0.5)
    guard = TipGuard(cfg, LIMIT, 0.25)
    settle(guard, -35.0)
    assert guard.step(*reading(-50.0, -80.0), np.zeros(2)).active
    settle(guard, -20.0, steps=20)  # still steep: held
    assert guard.active
    calm = [guard.step(*reading(0.0), np.zeros(2)).active for _ in range(30)]
    assert calm[0] and not calm[-1]
    first_free = calm.index(False)
    assert first_free >= 2  # the pitch estimate needs a few steps under 15 deg, then 0.5 s of calm


def test_stop_belts_stops_them_only_while_it_holds():
    guard = TipGuard(GuardConfig(stop_belts=True), LIMIT, 0.25)
    assert guard.step(*reading(0.0), np.zeros(2)).drive
    settle(guard, -40.0)
    assert not guard.step(*reading(-60.0, -90.0), np.zeros(2)).drive


@pytest.mark.parametrize(("sign", "scale"), [(1, -0.5), (-1, 1.0)])
def test_reverse_backs_a_chair_tipping_backwards_off_and_only_that(sign, scale):
    """Nose-up (a climb beyond the chair): belts backwards at reverse_fraction; nose-down: as stop_belts says."""
    guard = TipGuard(GuardConfig(reverse_fraction=0.5), LIMIT, 0.25)
    settle(guard, sign * 35.0)
    d = guard.step(*reading(sign * 48.0, sign * 60.0), np.zeros(2))
    assert d.active and d.belt_scale == scale and d.drive == (scale > 0)


def test_a_refused_climb_keeps_the_belts_stopped_until_reset():
    guard = TipGuard(GuardConfig(reverse_fraction=0.5, refuse_climb=True, hold_s=0.5), LIMIT, 0.25)
    settle(guard, 35.0)
    assert guard.step(*reading(48.0, 60.0), np.zeros(2)).belt_scale == -0.5
    after = [guard.step(*reading(0.0), np.array([0.1, 0.1])) for _ in range(40)]
    assert not after[-1].active and guard.refused
    assert all(d.belt_scale in (-0.5, 0.0) for d in after) and after[-1].belt_scale == 0.0
    assert after[-1].flippers_rad == (0.1, -LIMIT)  # where the guard held them: rear pair braced
    guard.reset()
    assert guard.step(*reading(0.0), np.zeros(2)).belt_scale == 1.0


def test_a_chair_braced_tipping_forwards_is_not_refused():
    guard = TipGuard(GuardConfig(reverse_fraction=0.5, refuse_climb=True, hold_s=0.5), LIMIT, 0.25)
    settle(guard, -35.0)
    assert guard.step(*reading(-48.0, -60.0), np.zeros(2)).active
    after = [guard.step(*reading(0.0), np.zeros(2)) for _ in range(40)]
    assert not after[-1].active and not guard.refused and after[-1].belt_scale == 1.0


@given(gyro=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3),
       accel=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=3, max_size=3),
       policy=st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=2))
def test_the_command_is_always_finite_and_within_the_limits(gyro, accel, policy):
    guard = TipGuard(GuardConfig(), LIMIT, 0.25)
    for _ in range(3):
        d = guard.step(np.array(gyro), np.array(accel), np.array(policy))
        assert all(math.isfinite(f) and abs(f) <= LIMIT for f in d.flippers_rad)


@pytest.mark.parametrize("bad", [{"engage_deg": 0}, {"release_deg": 50.0}, {"filter_gain": 1.5},
                                 {"horizon_s": float("nan")}, {"reverse_fraction": 1.5}, {"engage_down_deg": 10.0},
                                 {"reverse_fraction": -0.1}])
def test_a_bad_setting_is_refused_by_name(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        GuardConfig(**bad)
    with pytest.raises(ValueError, match="limit_rad"):
        TipGuard(GuardConfig(), float("nan"), 0.25)


def test_engage_down_deg_sets_the_nose_down_threshold_apart():
    guard = TipGuard(GuardConfig(engage_deg=45.0, engage_down_deg=90.0), LIMIT, 0.25)
    settle(guard, -40.0)
    assert not guard.step(*reading(-60.0, -90.0), np.zeros(2)).active  # nose down: left alone
    guard.reset()
    settle(guard, 35.0)
    assert guard.step(*reading(48.0, 60.0), np.zeros(2)).active  # nose up: still at 45 deg
