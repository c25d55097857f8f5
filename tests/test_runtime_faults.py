"""The runtime's fault semantics (docs/deploy.md, "Fault semantics", clauses F1-F9): one regression test per
defect measured on commit 033f9cb, and one per clause (the state machine is tests/test_runtime_machine.py)."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from flipper_rl.deploy import Runtime, RuntimeConfig

GOOD = np.full((34, 34), 2.0, np.float32)
HALF_PI = math.pi / 2


def _sensors(rt: Runtime, t: float, cameras=("front", "back"), imu=True, joints=True) -> None:
    for side in cameras:
        rt.depth(side, GOOD, t)
    if imu:
        rt.imu(t, [0.0, 0.0, 0.0], [0.0, 0.0, 9.81])
    if joints:
        rt.joints(t, 0.1, -0.1)


def _started(model, config=None) -> Runtime:
    """A runtime that has driven two good steps (t = 0 and 0.25)."""
    rt = Runtime(model, config=config)
    for t in (0.0, 0.25):
        _sensors(rt, t)
        assert rt.step(t).status == "ok"
    return rt


def _statuses(commands) -> list[str]:
    return [c.status for c in commands]


# --- regressions: each case measured on commit 033f9cb ---------------------------------------------------

@pytest.mark.parametrize("stamp", [1e9, math.nan, math.inf])
def test_a_frame_stamped_in_the_future_or_not_finite_then_silence_goes_safe(exported_small, stamp):
    """F1, F2, F6, F8: before, status ok and drive True for 4.5 s on the frozen frame."""
    rt = _started(exported_small["actor-2d"][1])
    rt.depth("front", GOOD, stamp)
    out = []
    for k in range(3, 21):  # 0.5 .. 4.75 s: every sensor but the front camera
        t = k * 0.25
        _sensors(rt, t, cameras=("back",))
        out.append(rt.step(t))
    assert not any(c.drive for c in out)
    assert _statuses(out) == ["hold"] * 4 + ["safe"] * 14  # the fault began at 0.5 s: safe at 1.5 s
    assert rt.rejected["front"] == 1 and "front depth" in out[0].reason


@pytest.mark.parametrize("stamp", [math.nan, math.inf, 1e9])
def test_encoders_stamped_nan_inf_or_in_the_future_then_silence_go_safe(exported_small, stamp):
    """F1, F2, F8: before, status ok and drive True."""
    rt = _started(exported_small["actor-2d"][1])
    accepted = rt.joints(stamp, 0.3, -0.3)
    assert accepted == math.isfinite(stamp)  # a future stamp is only known to be one at the step
    out = []
    for k in range(3, 21):
        t = k * 0.25
        _sensors(rt, t, joints=False)
        out.append(rt.step(t))
    assert _statuses(out) == ["hold"] * 4 + ["safe"] * 14 and not any(c.drive for c in out)
    assert rt.rejected["joints"] == 1
    np.testing.assert_allclose(out[-1].command, [0.1, -0.1], atol=1e-6)  # the last valid reading


@pytest.mark.parametrize("bad", [math.nan, math.inf, 0.25, 0.1])
def test_a_step_time_not_finite_or_not_increasing_is_refused(exported_small, bad):
    """F7: before, one step(nan) and then every sensor dead for 4.25 s gave hold with drive True, never safe;
    step(0.25) three times ran the network three times and advanced the frame stacks."""
    rt = _started(exported_small["actor-2d"][1])
    runs = []
    session = rt.session
    rt.session = type("Counting", (), {"run": lambda self, *a: runs.append(1) or session.run(*a)})()
    refused = rt.step(bad)
    assert refused.status == "hold" and not refused.drive and "refused" in refused.reason
    assert runs == [] and rt.rejected["step"] == 1
    out = [rt.step(k * 0.25) for k in range(2, 20)]  # nothing arrives any more (0.5 .. 4.75 s)
    assert runs == [] and out[0].status == "hold"
    assert all(c.status == "safe" for c in out[3:])  # the fault counts from 0.25 s, the last good step
    assert not any(c.drive for c in out)


def test_repeated_step_times_neither_run_the_network_nor_advance_the_stacks(exported_small):
    """F7: a driver that sends its messages and calls step(0.25) three times (before, the network ran three
    times): the network runs once, and the runtime acts afterwards exactly as one asked once."""
    model = exported_small["actor-2d"][1]
    once, thrice = Runtime(model), Runtime(model)
    runs = []
    session = thrice.session
    thrice.session = type("Counting", (), {"run": lambda self, *a: runs.append(1) or session.run(*a)})()
    rng = np.random.default_rng(0)
    for k in range(6):
        t = k * 0.25
        frame = rng.uniform(0.5, 4.5, (34, 34)).astype(np.float32)
        out = {}
        for rt, calls in ((once, 1), (thrice, 3 if k == 1 else 1)):
            out[rt] = []
            for _ in range(calls):
                rt.depth("front", frame, t)
                rt.depth("back", frame[::-1], t)
                rt.imu(t, [0.1 * k, 0.0, 0.0], [0.0, 0.0, 9.81])
                rt.joints(t, 0.05 * k, -0.05 * k)
                out[rt].append(rt.step(t))
        assert _statuses(out[once]) == ["ok"] and _statuses(out[thrice]) == ["ok"] + ["hold"] * (len(out[thrice]) - 1)
        np.testing.assert_array_equal(out[once][0].command, out[thrice][0].command)
    assert len(runs) == 6 and thrice.rejected["step"] == 2


@pytest.mark.parametrize("reading", [1e6, 3.0, math.nan])
def test_an_encoder_reading_outside_the_limits_is_rejected_and_the_safe_command_stays_within_them(
        exported_small, reading):
    """F4, F9: before, the safe command after an encoder reading of 1e6 rad was [1e6, -1e6]."""
    rt = _started(exported_small["actor-2d"][1])
    assert not rt.joints(0.3, reading, -reading)
    out = [rt.step(k * 0.25) for k in range(2, 8)]  # nothing arrives any more
    assert out[0].status == "hold" and "encoders" in out[0].reason and out[-1].status == "safe"
    np.testing.assert_allclose(out[-1].command, [0.1, -0.1], atol=1e-6)


def test_an_encoder_reading_just_past_a_limit_is_taken_but_the_safe_posture_is_clamped(exported_small):
    """F4, F9: within ``encoder_margin_rad`` of a limit a reading is taken; the posture never leaves the limits."""
    rt = _started(exported_small["actor-2d"][1], RuntimeConfig(safe_after_s=0.0))
    assert rt.joints(0.3, HALF_PI + 0.04, -HALF_PI - 0.04)
    rt.depth("back", GOOD, 0.5)
    safe = rt.step(0.5)  # no IMU sample since 0.25 s
    assert safe.status == "safe" and safe.command.tolist() == pytest.approx([HALF_PI, -HALF_PI])


def test_a_safe_posture_outside_the_flipper_limits_is_refused_in_one_line(exported_small):
    """F9: before, RuntimeConfig(safe_flippers_rad=(100, -100)) was accepted."""
    with pytest.raises(ValueError, match=r"^safe_flippers_rad\[0\]=100 is out of range; allowed: >= -1.5708 "
                                         r"and <= 1.5708$"):
        RuntimeConfig(safe_flippers_rad=(100, -100))
    with pytest.raises(ValueError, match="safe_flippers_rad.*not finite"):
        RuntimeConfig(safe_flippers_rad=(0.0, math.nan))
    model = exported_small["actor-2d"][1]
    rt = Runtime(model)
    raw = copy.deepcopy(rt.contract.raw)
    raw["outputs"][1]["components"][0]["scale"] = 0.5  # a robot whose front flippers reach +-0.5 rad
    narrow = dataclasses.replace(rt.contract, raw=raw)
    with pytest.raises(ValueError, match=r"^safe_flippers_rad\[0\]=1.0 is outside the model's flipper limits; "
                                         r"allowed: -0.5 to 0.5 rad$"):
        Runtime(narrow, config=RuntimeConfig(safe_flippers_rad=(1.0, 0.0)))
    assert Runtime(narrow).limits[1].tolist() == pytest.approx([0.5, HALF_PI])


@pytest.mark.parametrize("pixel", [math.nan, math.inf, 0.0])
def test_blind_frames_are_a_fault_after_blind_timeout_and_at_once_from_the_start(exported_small, pixel):
    """F5: before, all-NaN, all-inf and all-zero images gave status ok, drive True for ever."""
    model = exported_small["actor-2d"][1]
    blind = np.full((34, 34), pixel, np.float32)
    rt = _started(model, RuntimeConfig(blind_timeout_s=0.6))
    out = []
    for k in range(2, 10):  # 0.5 .. 2.25 s, the front camera blind
        t = k * 0.25
        _sensors(rt, t, cameras=("back",))
        rt.depth("front", blind, t)
        out.append(rt.step(t))
    # last sighted at 0.25 s: ok while blind for at most 0.6 s, then hold, safe 1 s after the first hold
    assert _statuses(out) == ["ok", "ok", "hold", "hold", "hold", "hold", "safe", "safe"]
    assert "blind" in out[2].reason
    fresh = Runtime(model)  # blind from the start: never a command
    for k in range(4):
        _sensors(fresh, k * 0.25, cameras=("back",))
        fresh.depth("front", blind, k * 0.25)
        assert fresh.step(k * 0.25).status != "ok"
    strict = _started(model, RuntimeConfig(blind_timeout_s=0.0))
    _sensors(strict, 0.5, cameras=("back",))
    strict.depth("front", blind, 0.5)
    assert strict.step(0.5).status == "hold"


def test_stamps_within_the_future_tolerance_are_taken_and_beyond_it_rejected(exported_small):
    """F2, F3: a frame 40 ms ahead of the step is clock skew; 60 ms ahead is a fault; an older one is out of order."""
    rt = _started(exported_small["actor-2d"][1])
    _sensors(rt, 0.54, imu=False)
    rt.imu(0.5, [0, 0, 0], [0, 0, 9.81])  # an IMU sample after 0.5 s would belong to the next period
    assert rt.step(0.5).status == "ok"
    _sensors(rt, 0.75, cameras=("back",))
    rt.depth("front", GOOD, 0.81)
    assert rt.step(0.75).status == "hold" and rt.rejected["front"] == 1
    _sensors(rt, 1.0)
    assert rt.step(1.0).status == "ok"
    _sensors(rt, 1.25, cameras=("back",))
    rt.depth("front", GOOD, 0.9)  # older than the front camera's newest valid frame (1.0 s)
    assert rt.step(1.25).status == "hold" and rt.rejected["front"] == 2


def test_a_late_imu_sample_or_one_from_the_future_is_a_fault(exported_small):
    """F2, F6: the IMU's newest sample must be younger than imu_timeout_s; one far ahead is rejected and
    does not block the samples after it."""
    rt = _started(exported_small["actor-2d"][1])
    _sensors(rt, 1.0, imu=False)
    rt.imu(0.6, [0, 0, 0], [0, 0, 9.81])  # in the period (0.25, 1.0], but 0.4 s old
    assert rt.step(1.0).status == "hold"
    _sensors(rt, 1.25)
    rt.imu(1e9, [0, 0, 0], [0, 0, 9.81])
    assert rt.step(1.25).status == "hold" and rt.rejected["imu"] == 1
    _sensors(rt, 1.5)
    assert rt.step(1.5).status == "ok"
