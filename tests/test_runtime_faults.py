"""The runtime's fault semantics (docs/deploy.md, "Fault semantics", clauses F1-F9): one regression test per
defect measured on commit 033f9cb, and a Hypothesis state machine that drives a real (small) exported
policy with random interleavings of good, late, future-stamped, NaN-stamped, NaN-valued, blind,
out-of-limit, repeated-time and backwards-time inputs against a model of the clauses."""

from __future__ import annotations

import copy
import dataclasses
import math
import time

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule, run_state_machine_as_test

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


# --- the state machine -----------------------------------------------------------------------------------

# Times are whole milliseconds and every threshold ends in 5 ms, so that no comparison sits on a float edge.
CONFIG = dict(depth_timeout_s=0.305, imu_timeout_s=0.305, joints_timeout_s=0.305, safe_after_s=1.005,
              future_tolerance_s=0.055, blind_timeout_s=1.005, encoder_margin_rad=0.05)
TIMEOUT_MS = {"front": 305, "back": 305, "imu": 305, "joints": 305}
TOL_MS, SAFE_MS, BLIND_MS = 55, 1005, 1005
OFFSETS_MS = [-1500, -400, -200, -50, 0, 20, 100, 240, 2000]
STEPS_MS = [10, 100, 250, 250, 400, 1300]
FRAMES = {"good": GOOD, "nan": np.full((34, 34), np.nan, np.float32), "inf": np.full((34, 34), np.inf, np.float32),
          "zero": np.zeros((34, 34), np.float32), "sparse": np.where(np.arange(34 * 34).reshape(34, 34) % 100 == 0,
                                                                      2.0, 0.0).astype(np.float32)}
ANGLES = {"good": (0.1, -0.1), "edge": (1.6, -1.6), "past": (3.0, -3.0), "huge": (1e6, -1e6), "nan": (np.nan, 0.0)}
BAD_STAMPS = [math.nan, math.inf, -math.inf]
LIMIT = HALF_PI


def _channel() -> dict:
    return {"valid": None, "sighted": None, "blind": False, "pending": [], "problem": False}


class RuntimeMachine(RuleBasedStateMachine):
    """A model of clauses F1-F9 next to the runtime; every step's status, drive and command must agree."""

    rt: Runtime  # one runtime for every run (reset() at each start): building an ONNX session costs more

    @initialize()
    def start(self):
        self.rt.reset()
        self.clock = 0  # ms: the newest accepted step time, or 0 before any
        self.last_step = None
        self.ch = {side: _channel() for side in ("front", "back", "joints")}
        self.imu_queue, self.imu_last, self.imu_valid, self.imu_problem = [], -math.inf, None, False
        self.fault_since, self.safe, self.last_ok = None, False, None
        self.rejected = dict(self.rt.rejected)
        self.was_safe = False

    # --- inputs ---
    def _offer(self, name, stamp_ms, value, sighted=True):
        self.ch[name]["pending"].append((stamp_ms, value, sighted))

    @rule(side=st.sampled_from(["front", "back"]), offset=st.sampled_from(OFFSETS_MS),
          kind=st.sampled_from(list(FRAMES)))
    def frame(self, side, offset, kind):
        stamp = self.clock + offset
        assert self.rt.depth(side, FRAMES[kind], stamp / 1000)
        self._offer(side, stamp, None, kind == "good")

    @rule(side=st.sampled_from(["front", "back", "joints"]), stamp=st.sampled_from(BAD_STAMPS))
    def badly_stamped(self, side, stamp):
        ok = self.rt.joints(stamp, 0.1, -0.1) if side == "joints" else self.rt.depth(side, GOOD, stamp)
        assert not ok
        self.ch[side]["problem"] = True
        self.rejected[side] += 1

    @rule(offset=st.sampled_from(OFFSETS_MS), kind=st.sampled_from(list(ANGLES)))
    def encoders(self, offset, kind):
        stamp, angles = self.clock + offset, ANGLES[kind]
        taken = kind in ("good", "edge")
        assert self.rt.joints(stamp / 1000, *angles) == taken
        if taken:
            self._offer("joints", stamp, np.clip(angles, -LIMIT, LIMIT))
        else:
            self.ch["joints"]["problem"] = True
            self.rejected["joints"] += 1

    @rule(offset=st.sampled_from(OFFSETS_MS + [None]), nan=st.booleans())
    def imu(self, offset, nan):
        stamp = math.nan if offset is None else self.clock + offset
        gyro = [math.nan if nan else 0.1, 0.0, 0.0]
        taken = not nan and offset is not None and stamp >= self.imu_last
        assert self.rt.imu(stamp / 1000, gyro, [0.0, 0.0, 9.81]) == taken
        if taken:
            self.imu_last = stamp
            self.imu_queue.append(stamp)
        else:
            self.imu_problem = True
            self.rejected["imu"] += 1

    # --- steps ---
    @rule(dt=st.sampled_from(STEPS_MS))
    def all_good_then_step(self, dt):
        for side in ("front", "back"):
            self.frame(side, dt, "good")
        self.encoders(dt, "good")
        self.imu(dt, False)
        self.step(dt)

    @rule(dt=st.sampled_from(STEPS_MS), side=st.sampled_from(["front", "back"]),
          kind=st.sampled_from(["nan", "inf", "zero", "sparse"]))
    def one_camera_blind_then_step(self, dt, side, kind):
        """As above with one camera blind: only a stretch of these reaches blind_timeout_s with no other fault."""
        self.frame(side, dt, kind)
        self.frame("back" if side == "front" else "front", dt, "good")
        self.encoders(dt, "good")
        self.imu(dt, False)
        self.step(dt)

    @rule(dt=st.sampled_from(STEPS_MS), late=st.sampled_from(["front", "back", "joints", "imu"]),
          lag=st.sampled_from([100, 400, 1500]))
    def one_sensor_late_then_step(self, dt, late, lag):
        """All good but one sensor, stamped ``lag`` ms before the step: staleness with no other fault."""
        for side in ("front", "back"):
            self.frame(side, dt - (lag if side == late else 0), "good")
        self.encoders(dt - (lag if late == "joints" else 0), "good")
        self.imu(dt - (lag if late == "imu" else 0), False)
        self.step(dt)

    @rule(dt=st.sampled_from(STEPS_MS))
    def step(self, dt):
        t = self.clock + dt
        self._check(self.rt.step(t / 1000), t)

    @rule(kind=st.sampled_from(["nan", "inf", "same", "back"]))
    def bad_step(self, kind):
        if kind in ("same", "back") and self.last_step is None:
            kind = "nan"
        t = {"nan": math.nan, "inf": math.inf, "same": self.clock, "back": self.clock - 100}[kind]
        command = self.rt.step(t / 1000)
        self.rejected["step"] += 1
        if self.fault_since is None:
            self.fault_since = self.last_step
        assert command.status == ("safe" if self.safe else "hold") and not command.drive
        self._check_command(command)

    @rule()
    def reset(self):
        self.start()

    # --- the model ---
    def _take(self, name, t) -> bool:
        """Whether the sensor is a fault at t (F1-F6); takes its pending inputs."""
        c = self.ch[name]
        problem, best = c["problem"], None
        for stamp, value, sighted in c["pending"]:
            if stamp > t + TOL_MS or (c["valid"] is not None and stamp < c["valid"][0]):
                problem = True
                self.rejected[name] += 1
            elif best is None or stamp >= best[0]:
                best = (stamp, value, sighted)
        c["pending"], c["problem"] = [], False
        if best is not None:
            c["valid"], c["blind"] = best[:2], not best[2]
            if best[2]:
                c["sighted"] = best[0]
        if problem or c["valid"] is None or t - c["valid"][0] > TIMEOUT_MS[name]:
            return True
        return name != "joints" and (c["sighted"] is None or (c["blind"] and t - c["sighted"] > BLIND_MS))

    def _take_imu(self, t) -> bool:
        problem, self.imu_problem = self.imu_problem, False
        if self.imu_queue and self.imu_queue[-1] > t + TOL_MS:
            self.rejected["imu"] += 1
            self.imu_queue, self.imu_last = [], -math.inf
            return True
        taken = [s for s in self.imu_queue if s <= t]
        self.imu_queue = [s for s in self.imu_queue if s > t]
        if taken:
            self.imu_valid = taken[-1]
        return problem or not taken or t - self.imu_valid > TIMEOUT_MS["imu"]

    def _check(self, command, t):
        faults = [self._take(name, t) for name in ("front", "back")] + [self._take_imu(t), self._take("joints", t)]
        self.clock = self.last_step = t
        if not any(faults) and not self.safe:
            assert command.status == "ok" and command.drive, command.reason
            self.fault_since, self.last_ok = None, command
        else:
            self.fault_since = t if self.fault_since is None else self.fault_since
            if self.safe or t - self.fault_since >= SAFE_MS:
                self.safe = True
                assert command.status == "safe", command.reason
                posture = self.ch["joints"]["valid"][1] if self.ch["joints"]["valid"] is not None else (0.0, 0.0)
                np.testing.assert_allclose(command.command, posture, atol=1e-6)
            else:
                assert command.status == "hold", command.reason
                if self.last_ok is not None:
                    np.testing.assert_array_equal(command.command, self.last_ok.command)
            assert not command.drive
        self._check_command(command)

    def _check_command(self, command):
        assert np.all(np.isfinite(command.command)) and np.all(np.isfinite(command.action))
        assert np.all(np.abs(command.command[:2]) <= LIMIT + 1e-6)
        if self.was_safe:
            assert command.status == "safe"  # latched until reset()
        self.was_safe = command.status == "safe"
        if command.drive:
            for name in ("front", "back", "joints"):
                assert self.last_step - self.ch[name]["valid"][0] <= TIMEOUT_MS[name]
            assert self.last_step - self.imu_valid <= TIMEOUT_MS["imu"]

    @invariant()
    def counts_agree(self):
        assert self.rt.rejected == self.rejected


def test_random_interleavings_never_drive_blind(exported_small):
    """500 random interleavings of up to 40 rules each (about 17,000 in all; 4.5 s on one core, 2026-12-24)."""
    RuntimeMachine.rt = Runtime(exported_small["actor-2d"][1], config=RuntimeConfig(**CONFIG))
    start = time.perf_counter()
    run_state_machine_as_test(RuntimeMachine, settings=settings(max_examples=500, stateful_step_count=40,
                                                                deadline=None))
    print(f"state machine: 500 interleavings in {time.perf_counter() - start:.1f} s")
