"""A Hypothesis state machine that drives a real (small) exported policy through the runtime with random
interleavings of good, late, future-stamped, NaN-stamped, NaN-valued, blind, out-of-limit, repeated-time
and backwards-time inputs, against a model of the fault clauses F1-F9 (docs/deploy.md, "Fault semantics")."""

from __future__ import annotations

import math
import time

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule, run_state_machine_as_test

from flipper_rl.deploy import Runtime, RuntimeConfig

GOOD = np.full((34, 34), 2.0, np.float32)
HALF_PI = math.pi / 2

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
