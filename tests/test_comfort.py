"""ISO 2631-1 at the seat: the weightings against the standard's tables, the figures on signals whose answer
is known, the seat's sensors and cushion in the simulation, and the figures in every evaluation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from flipper_rl.sim.comfort import analog_gain, band, comfort_report, digital_weighting

# ISO 2631-1:1997 Table 3: weighting factors (x 1000) at one-third-octave frequencies
WK_TABLE = {0.5: 418, 1.0: 482, 2.0: 531, 2.5: 631, 3.15: 804, 4.0: 967, 5.0: 1039, 6.3: 1054, 8.0: 1036,
            10.0: 988, 12.5: 902, 16.0: 768, 20.0: 636, 31.5: 405, 40.0: 314, 63.0: 186, 80.0: 132}
WD_TABLE = {0.5: 853, 1.0: 1011, 1.25: 1008, 2.0: 890, 2.5: 776, 4.0: 512, 8.0: 253, 16.0: 125, 31.5: 63.2,
            63.0: 29.5}


@pytest.mark.parametrize(("name", "table"), [("Wk", WK_TABLE), ("Wd", WD_TABLE)])
def test_the_weightings_match_the_standards_table(name, table):
    freq = np.array(list(table))
    expected = np.array(list(table.values())) / 1000
    np.testing.assert_allclose(analog_gain(name, freq), expected, rtol=0.01)  # the table's 3 digits


@pytest.mark.parametrize("name", ["Wk", "Wd"])
def test_the_digital_filters_follow_the_analog_ones_at_400_hz(name):
    """The bilinear transform at 400 Hz: within 2 % up to 20 Hz (where a chair's vibration lies), and
    within 12 % at 63 Hz, where the frequency warping grows."""
    freq = np.array([0.5, 1, 2, 4, 8, 12.5, 20, 63])
    _, h = signal.sosfreqz(digital_weighting(name, 400.0), worN=2 * np.pi * freq / 400.0)
    ratio = np.abs(h) / analog_gain(name, freq)
    np.testing.assert_allclose(ratio[:-1], 1.0, atol=0.02)
    assert abs(ratio[-1] - 1) < 0.12


def _sine(freq_hz: float, amp: float, axis: int, seconds: float = 20.0, fs: float = 400.0) -> np.ndarray:
    t = np.arange(int(seconds * fs)) / fs
    a = np.zeros((len(t), 3))
    a[:, 2] = 9.81  # gravity, which the weightings must remove
    fade = np.clip(t / 1.0, 0.0, 1.0)  # a 1 s fade-in: no start-up transient in the filters
    a[:, axis] += amp * fade * np.sin(2 * np.pi * freq_hz * t)
    return a


@settings(max_examples=25, deadline=None)
@given(freq=st.sampled_from([1.0, 2.0, 4.0, 8.0, 16.0]), amp=st.floats(0.05, 5.0), axis=st.sampled_from([0, 2]))
def test_a_sine_weighs_as_the_table_says(freq, amp, axis):
    """A steady sine of RMS amp / sqrt 2 reads RMS x its weighting factor, crest factor sqrt 2, and the
    VDV of a sine over T: (3 T / 8)^(1/4) times its weighted amplitude."""
    report = comfort_report(_sine(freq, amp, axis), 400.0)
    name = "Wk" if axis == 2 else "Wd"
    gain = float(analog_gain(name, [freq])[0])
    assert report.weighted_rms_mps2[axis] == pytest.approx(amp * gain / np.sqrt(2), rel=0.04)  # the fade: -1.7 %
    assert report.crest_factor[axis] == pytest.approx(np.sqrt(2), rel=0.06)
    assert report.vdv_mps175[axis] == pytest.approx(amp * gain * (3 * 20.0 / 8) ** 0.25, rel=0.05)
    assert report.av_mps2 == pytest.approx(report.weighted_rms_mps2[axis], rel=1e-3)


def test_a_shock_shows_in_the_crest_factor_and_the_vdv_not_in_the_rms():
    calm = _sine(4.0, 0.2, 2)
    shocked = calm.copy()
    shocked[4000:4004, 2] += 60.0  # a 10 ms knock, as a step edge gives
    a, b = comfort_report(calm, 400.0), comfort_report(shocked, 400.0)
    assert b.crest_factor[2] > 9 > a.crest_factor[2]
    assert b.vdv_mps175[2] / a.vdv_mps175[2] > b.weighted_rms_mps2[2] / a.weighted_rms_mps2[2]
    assert b.mtvv_mps2[2] > a.mtvv_mps2[2] and b.peak_jerk_mps3 > 10 * a.peak_jerk_mps3


def test_the_comfort_bands():
    assert band(0.2) == "not uncomfortable" and band(0.5) == "a little uncomfortable"
    assert band(1.2) == "uncomfortable" and band(3.0) == "extremely uncomfortable"


def test_bad_signals_are_refused():
    with pytest.raises(ValueError, match="shape"):
        comfort_report(np.zeros((10, 2)), 400.0)
    with pytest.raises(ValueError, match="NaN"):
        comfort_report(np.full((10, 3), np.nan), 400.0)
    with pytest.raises(ValueError, match="250 Hz"):
        comfort_report(np.zeros((10, 3)), 100.0)


def _chair(cushion_hz: float):
    from flipper_rl.sim.robot_description import load_robot

    d = load_robot("tracked-chair")
    return dataclasses.replace(d, seat=dataclasses.replace(d.seat, cushion_hz=cushion_hz))


@pytest.mark.parametrize("passenger_kg", [40.0, 120.0])
def test_the_cushion_keeps_its_resonance_for_every_passenger(passenger_kg):
    """Dropped onto the cushion from its unloaded rest, the passenger rings at the description's 4.5 Hz,
    whatever its mass (the env rescales spring and damper), and settles by the static sag g / omega^2."""
    import gymnasium as gym
    import mujoco

    import flipper_rl

    env = gym.make(flipper_rl.ENV_ID, robot=_chair(4.5), passenger_kg=passenger_kg)
    env.reset(seed=0)
    base = env.unwrapped
    m, d = base.model, base.data
    qadr = m.jnt_qposadr[m.joint("cushion").id]
    dof = m.jnt_dofadr[m.joint("cushion").id]
    k, c, mass = m.jnt_stiffness[m.joint("cushion").id], m.dof_damping[dof], m.body_mass[m.body("passenger").id]
    assert mass == pytest.approx(passenger_kg)
    assert np.sqrt(k / mass) / (2 * np.pi) == pytest.approx(4.5, rel=1e-5)  # to the MJCF's printed digits
    assert c / (2 * np.sqrt(k * mass)) == pytest.approx(0.4, rel=1e-5)
    sag = []
    for _ in range(400):
        mujoco.mj_step(m, d)
        sag.append(d.qpos[qadr])
    assert np.mean(sag[-100:]) == pytest.approx(-9.81 / (2 * np.pi * 4.5) ** 2, rel=0.15)
    env.close()


def test_every_evaluation_reports_the_ride_and_a_cushion_softens_it():
    from flipper_rl.control.eval_table import format_table
    from flipper_rl.control.evaluation import evaluate
    from flipper_rl.control.reference import make_controller

    rides = {}
    for hz in (0.0, 4.5):
        summary, results = evaluate(lambda seed: make_controller("scripted", seed), 2, 0,
                                    {"robot": _chair(hz), "passenger_kg": 80.0}, progress=False)
        assert all(r.comfort_av_mps2 > 0 and r.peak_seat_pitch_deg is not None for r in results)
        rides[hz] = summary["mean_comfort_av_mps2"]
    assert rides[4.5] < 0.8 * rides[0.0]  # the cushion takes out the contacts' ringing
    assert "seat comfort a_v" in format_table(summary, "t")


def test_the_comfort_reward_scores_the_seat_as_the_comfort_figures_do():
    """Step by step, the env's seat terms equal the batch filters run over the whole episode so far (the
    streaming filters carry their state exactly) and the IMU terms are 0."""
    import gymnasium as gym

    import flipper_rl
    from flipper_rl.control.reference import make_controller
    from flipper_rl.envs.seat_log import SeatLog
    from flipper_rl.sim.comfort import weighted

    env = gym.make(flipper_rl.ENV_ID, robot=_chair(4.5), passenger_kg=80.0, reward="comfort", seat_tilt_weight=3.0)
    obs, _ = env.reset(seed=1)
    base = env.unwrapped
    log = SeatLog()
    log.attach(base)
    controller = make_controller("scripted", 1)
    controller.reset(1)
    used, pitched = 1, False
    for _ in range(40):
        obs, reward, term, trunc, info = env.step(controller.act(obs, base))
        rows = log.samples
        a = rows[:, :3] - rows[0, :3]
        aw = np.stack([weighted(a[:, i], "Wd" if i < 2 else "Wk", log.fs_hz) for i in range(3)], axis=1)[used:]
        assert info["reward_seat_accel"] == pytest.approx(-np.mean(np.sum(aw**2, axis=1)), rel=1e-6, abs=1e-12)
        assert info["reward_seat_tilt"] == pytest.approx(-3.0 * np.mean(rows[used:, 4] ** 2), rel=1e-9, abs=1e-15)
        assert info["reward_gyro"] == 0.0 and info["reward_inclination"] == 0.0
        pitched |= info["reward_seat_tilt"] < -1e-4
        used = len(rows)
        if term or trunc:
            break
    assert pitched  # the flight tilts the seat: the term was exercised


def test_physics_hooks_step_the_same_trajectory():
    """With a hook the env steps its physics one step at a time; the trajectory is the same bit for bit."""
    import gymnasium as gym

    import flipper_rl

    positions = []
    for hook in (None, lambda env: None):
        env = gym.make(flipper_rl.ENV_ID)
        env.reset(seed=3)
        if hook is not None:
            env.unwrapped.physics_hooks.append(hook)
        trace = []
        for k in range(12):
            _, _, _, _, info = env.step(np.array([0.3 * np.sin(k), -0.2], np.float32))
            trace.append((info["x_m"], info["z_m"], info["pitch_rad"]))
        positions.append(np.array(trace))
        env.close()
    np.testing.assert_array_equal(positions[0], positions[1])


def test_the_last_step_of_an_episode_carries_its_ride_in_info():
    """SeatComfort: info["comfort"] only at the last step (also a truncated one), the same figures a SeatLog
    of the same episode gives; none below 250 Hz; evaluation reads them through it and leaves no recorder."""
    import gymnasium as gym

    import flipper_rl
    from flipper_rl.control.evaluation import run_episode
    from flipper_rl.control.reference import make_controller
    from flipper_rl.envs.seat_log import SeatComfort, SeatLog

    env = SeatComfort(gym.make(flipper_rl.ENV_ID, robot=_chair(4.5), passenger_kg=80.0, max_episode_steps=6))
    obs, _ = env.reset(seed=2)
    direct = SeatLog()
    direct.attach(env.unwrapped)
    infos = [env.step(np.array([0.2, -0.1], np.float32))[4] for _ in range(6)]
    assert ["comfort" in info for info in infos] == [False] * 5 + [True]  # truncated by the time limit
    assert infos[-1]["comfort"] == direct.report().to_dict()
    direct.detach()
    assert env.unwrapped.physics_hooks == []  # the wrapper let go of the env at the episode's end
    controller = make_controller("scripted", 0)
    hooks = []
    result = run_episode(env, controller, seed=0,
                         on_step=lambda o, a, i: hooks.append(len(env.unwrapped.physics_hooks)))
    # already wrapped: one recorder (no second one), gone at the last step
    assert set(hooks[:-1]) == {1} and hooks[-1] == 0 and result.comfort_av_mps2 > 0
    env.close()

    class Broken:
        def reset(self, seed=None):
            pass

        def act(self, obs, env):
            raise RuntimeError("a controller fault")

    bare = gym.make(flipper_rl.ENV_ID)
    with pytest.raises(RuntimeError, match="fault"):
        run_episode(bare, Broken(), seed=0)
    assert bare.unwrapped.physics_hooks == []  # no recorder left behind on the caller's env
    coarse = SeatComfort(gym.make(flipper_rl.ENV_ID, physics_dt_s=0.01, max_episode_steps=2))
    coarse.reset(seed=0)
    assert all("comfort" not in coarse.step(np.zeros(2, np.float32))[4] for _ in range(2))
    with pytest.raises(ValueError, match="SeatComfort needs the stairs"):
        SeatComfort(gym.make("Pendulum-v1"))
