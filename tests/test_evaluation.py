"""The one episode loop and result format, on a scripted env whose every number is known in advance."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from flipper_rl.control.eval_table import format_table
from flipper_rl.control.evaluation import (
    FLIP_KEYS,
    SUCCESS_KEYS,
    EpisodeResult,
    evaluate,
    evaluate_env,
    info_flag,
    run_episode,
    summarize,
)
from flipper_rl.sim.terrain.stairs import StairSpec

SCRIPTED_ID = "FlipperEvalScripted-v0"
FLIGHT = StairSpec(num_steps=4, rise_m=0.15, tread_m=0.31, friction=0.9)


class ScriptedEnv(gym.Env):
    """Plays ``script``: one ``(reward, terminated, truncated, info)`` per step; the observation counts steps.

    Every instance, reset and close is recorded in class-level lists, so tests can check what
    :func:`evaluate` built, how it reset it and that it closed it.
    """

    metadata: dict = {"render_modes": []}
    made: list[ScriptedEnv] = []

    def __init__(self, script=None, label: str = "") -> None:
        self.script = script if script is not None else _stairs_script()
        self.label, self.resets, self.closed, self.t = label, [], False, 0
        self.observation_space = spaces.Box(-100.0, 100.0, (1,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        ScriptedEnv.made.append(self)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.resets.append((seed, options))
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        reward, terminated, truncated, info = self.script[self.t]
        self.t += 1
        return np.full(1, self.t, np.float32), reward, terminated, truncated, dict(info)

    def close(self):
        self.closed = True


if SCRIPTED_ID not in gym.registry:
    gym.register(SCRIPTED_ID, entry_point=ScriptedEnv)


def _stairs_script(success: bool = True) -> list:
    """Three steps of a stairs-like env: rewards 1.5, -0.5, 2.0; squared gyro 0.1, 0.2, 0.6."""
    last = {"sq_gyro": 0.6, "goal_reached": success, "flipped": False, "time_s": 0.75,
            "climbed_fraction": 1.0 if success else 0.4, "stairs": FLIGHT}
    return [(1.5, False, False, {"sq_gyro": 0.1}), (-0.5, False, False, {"sq_gyro": 0.2}), (2.0, True, False, last)]


class Recorder:
    """A controller that records its seeds and what it was shown, and acts ``(step / 10, -1)``."""

    def __init__(self, seed: int = -1) -> None:
        self.made_with, self.seeds, self.shown = seed, [], []

    def reset(self, seed: int) -> None:
        self.seeds.append(seed)

    def act(self, obs, env):
        self.shown.append((float(obs[0]), env))
        return np.array([obs[0] / 10, -1.0], np.float32)


def test_info_flag_reads_the_first_key_present_as_a_bool():
    assert info_flag({"success": 0, "is_success": 1}, SUCCESS_KEYS) is False
    assert info_flag({"is_success": np.True_}, SUCCESS_KEYS) is True
    assert info_flag({"flip": 1}, FLIP_KEYS) is True
    assert info_flag({"time_s": 3.0}, SUCCESS_KEYS) is None


def test_run_episode_fills_every_field_on_a_stairs_like_env():
    env, controller, steps = gym.make(SCRIPTED_ID), Recorder(), []
    options = {"stairs": FLIGHT}
    result = run_episode(env, controller, 7, options, on_step=lambda *args: steps.append(args))
    assert result == EpisodeResult(seed=7, success=True, flipped=False, episode_return=3.0, steps=3,
                                   climbed_fraction=1.0, time_to_goal_s=0.75,
                                   mean_sq_gyro=pytest.approx((0.1 + 0.2 + 0.6) / 3), rise_m=0.15, tread_m=0.31,
                                   num_steps=4, friction=0.9, terrain_kind="stairs-up")
    assert controller.seeds == [7] and env.unwrapped.resets == [(7, options)]
    # the controller sees each observation before the step and the unwrapped env
    assert [obs for obs, _ in controller.shown] == [0.0, 1.0, 2.0]
    assert all(shown is env.unwrapped for _, shown in controller.shown)
    # on_step gets the observation after the step, the action taken and that step's info
    assert [float(obs[0]) for obs, _, _ in steps] == [1.0, 2.0, 3.0]
    actions = np.array([[0.0, -1.0], [0.1, -1.0], [0.2, -1.0]], np.float32)
    np.testing.assert_array_equal([action for _, action, _ in steps], actions)
    assert [info["sq_gyro"] for _, _, info in steps] == [0.1, 0.2, 0.6]


def test_run_episode_without_success_has_no_time_to_goal():
    result = run_episode(gym.make(SCRIPTED_ID, script=_stairs_script(success=False)), Recorder(), 0)
    assert result.success is False and result.time_to_goal_s is None and result.climbed_fraction == 0.4


def test_run_episode_on_an_env_without_stairs_fields():
    """Truncation ends the episode too; the flags come from the other usual keys, the stairs fields stay None."""
    script = [(0.25, False, False, {}), (-1.0, False, True, {"is_success": 1, "flip": 0, "time_s": 9.0})]
    result = run_episode(gym.make(SCRIPTED_ID, script=script), Recorder(), 3)
    assert result == EpisodeResult(seed=3, success=True, flipped=False, episode_return=-0.75, steps=2,
                                   time_to_goal_s=9.0)
    result = run_episode(gym.make(SCRIPTED_ID, script=[(5.0, True, False, {})]), Recorder(), 4)
    assert (result.success, result.flipped, result.episode_return, result.steps) == (None, None, 5.0, 1)


def test_run_episode_reads_the_terrain_and_the_flip_direction_of_the_last_step():
    """A terrain that is not a flight up (info ``terrain``, no ``stairs``): its kind and friction, no
    flight fields; the flip direction the env reports."""
    ramp = SimpleNamespace(kind="ramp", friction=0.8)
    last = {"flipped": True, "goal_reached": False, "flip_direction": "nose", "terrain": ramp}
    result = run_episode(gym.make(SCRIPTED_ID, script=[(-1000.0, True, False, last)]), Recorder(), 0)
    assert (result.terrain_kind, result.friction, result.flip_direction) == ("ramp", 0.8, "nose")
    assert (result.rise_m, result.tread_m, result.num_steps) == (None, None, None)
    # "terrain" wins over the older "stairs" key when an env reports both
    both = {**last, "stairs": FLIGHT}
    result = run_episode(gym.make(SCRIPTED_ID, script=[(-1000.0, True, False, both)]), Recorder(), 0)
    assert (result.terrain_kind, result.friction) == ("ramp", 0.8)


def test_steps_without_a_gyro_reading_add_nothing_to_the_mean():
    script = [(0.0, False, False, {}), (0.0, False, False, {}), (0.0, True, False, {"sq_gyro": 0.6})]
    assert run_episode(gym.make(SCRIPTED_ID, script=script), Recorder(), 0).mean_sq_gyro == pytest.approx(0.2)


def _result(seed, success, flipped, ret, steps, climbed=None, time_s=None, gyro=None) -> EpisodeResult:
    return EpisodeResult(seed, success, flipped, ret, steps, climbed, time_s, gyro)


def test_summarize_by_hand():
    results = [_result(0, True, False, 10.0, 100, 1.0, 20.0, 0.5), _result(1, False, True, -2.0, 40, 0.25, None, 1.5),
               _result(2, True, False, 4.0, 60, 1.0, 30.0, 1.0), _result(3, False, False, 0.0, 200, 0.0, None, 0.2)]
    summary = summarize(results)
    assert list(summary) == ["episodes", "success_rate", "flip_rate", "physics_failure_rate", "mean_return",
                             "std_return", "mean_climbed_fraction", "mean_time_to_goal_s", "mean_sq_gyro",
                             "mean_episode_steps", "min_stability_margin_deg", "min_sustained_margin_deg",
                             "max_tilt_deg",
                             "mean_comfort_av_mps2", "mean_comfort_vdv_z_mps175", "max_comfort_crest_factor",
                             "mean_peak_jerk_mps3", "max_seat_pitch_deg", "max_seat_pitch_rate_deg_s",
                             "roll_over_rate", "pitch_over_rate"]  # added last: the earlier keys stay put
    for r, margin, av, pitch in zip(results, (12.0, -3.0, None, 7.5), (0.5, None, 1.5, 1.0),
                                    (3.0, 9.0, None, 4.0), strict=True):
        r.min_stability_margin_deg, r.comfort_av_mps2, r.peak_seat_pitch_deg = margin, av, pitch
    summary = summarize(results)
    assert summary == pytest.approx({
        "episodes": 4, "success_rate": 0.5, "flip_rate": 0.25, "physics_failure_rate": None, "mean_return": 3.0,
        "std_return": np.sqrt((49 + 25 + 1 + 9) / 4), "mean_climbed_fraction": 0.5625,
        "mean_time_to_goal_s": 25.0, "mean_sq_gyro": 0.8, "mean_episode_steps": 100.0,
        "min_stability_margin_deg": -3.0, "min_sustained_margin_deg": None,  # the smallest, skipping Nones
        "max_tilt_deg": None,
        "mean_comfort_av_mps2": 1.0, "mean_comfort_vdv_z_mps175": None, "max_comfort_crest_factor": None,
        "mean_peak_jerk_mps3": None, "max_seat_pitch_deg": 9.0, "max_seat_pitch_rate_deg_s": None,
        "roll_over_rate": None, "pitch_over_rate": None})  # no terrain: not the stairs env


def test_summarize_leaves_what_the_env_does_not_report_as_none():
    summary = summarize([_result(0, None, None, 1.0, 10), _result(1, None, True, 3.0, 30)])
    assert summary == {"episodes": 2, "success_rate": None, "flip_rate": 1.0, "physics_failure_rate": None,
                       "mean_return": 2.0, "std_return": 1.0,
                       "mean_climbed_fraction": None, "mean_time_to_goal_s": None, "mean_sq_gyro": None,
                       "mean_episode_steps": 20.0, "min_stability_margin_deg": None,
                       "min_sustained_margin_deg": None, "max_tilt_deg": None, "mean_comfort_av_mps2": None,
                       "mean_comfort_vdv_z_mps175": None, "max_comfort_crest_factor": None,
                       "mean_peak_jerk_mps3": None, "max_seat_pitch_deg": None, "max_seat_pitch_rate_deg_s": None,
                       "roll_over_rate": None, "pitch_over_rate": None}
    assert all(type(v) in (int, float, type(None)) for v in summary.values())  # plain JSON types
    with pytest.raises(ValueError, match="at least one episode"):
        summarize([])


def test_evaluate_env_seeds_each_episode_and_asks_for_its_options(capsys):
    env, controller = gym.make(SCRIPTED_ID), Recorder()
    summary, results = evaluate_env(env, controller, 3, seed=5, episode_options=lambda s: {"stairs": s * 10},
                                    progress=True)
    assert [r.seed for r in results] == controller.seeds == [5, 6, 7]
    assert env.unwrapped.resets == [(5, {"stairs": 50}), (6, {"stairs": 60}), (7, {"stairs": 70})]
    assert summary == summarize(results) and summary["episodes"] == 3
    err = capsys.readouterr().err
    assert "eval:" in err and "ep/s" in err and "success=1.00" in err  # the running success rate
    assert err.endswith("\r") and "\n" not in err, "the bar erases itself: the summary table follows cleanly"
    _, results = evaluate_env(env, controller, 1, seed=0)
    assert env.unwrapped.resets[-1] == (0, None)
    assert capsys.readouterr().err == ""  # no bar unless asked for


@pytest.mark.parametrize("episodes", [0, -1, 2.0, True, "3"])
def test_episode_counts_must_be_whole_numbers_of_at_least_one(episodes):
    ScriptedEnv.made.clear()
    with pytest.raises(ValueError, match=f"episodes={episodes!r} must be a whole number >= 1"):
        evaluate_env(gym.make(SCRIPTED_ID), Recorder(), episodes, 0)
    with pytest.raises(ValueError, match=f"episodes={episodes!r} must be a whole number >= 1"):
        evaluate(Recorder, episodes, env_id=SCRIPTED_ID)
    assert len(ScriptedEnv.made) == 1, "evaluate refuses before it builds an env"


def test_evaluate_builds_the_env_and_controller_it_is_told_and_closes_the_env():
    ScriptedEnv.made.clear()
    controllers = []

    def make(seed):
        controllers.append(Recorder(seed))
        return controllers[-1]

    summary, results = evaluate(make, 2, seed=11, env_kwargs={"label": "kw"}, progress=False, env_id=SCRIPTED_ID,
                                episode_options=lambda s: {"n": s})
    (env,) = ScriptedEnv.made
    assert env.label == "kw" and env.closed
    assert [c.made_with for c in controllers] == [11] and controllers[0].seeds == [11, 12]
    assert env.resets == [(11, {"n": 11}), (12, {"n": 12})]
    assert summary["success_rate"] == 1.0 and [r.seed for r in results] == [11, 12]


def test_evaluate_defaults_to_seed_zero_and_a_progress_bar(capsys):
    controllers = []

    def make(seed):
        controllers.append(Recorder(seed))
        return controllers[-1]

    _, results = evaluate(make, 2, env_id=SCRIPTED_ID)
    assert [r.seed for r in results] == [0, 1] and controllers[0].made_with == 0
    assert "eval:" in capsys.readouterr().err


def test_evaluate_closes_the_env_when_the_controller_fails():
    ScriptedEnv.made.clear()

    class Broken(Recorder):
        def act(self, obs, env):
            raise RuntimeError("controller failed")

    with pytest.raises(RuntimeError, match="controller failed"):
        evaluate(Broken, 1, env_id=SCRIPTED_ID, progress=False)
    assert ScriptedEnv.made[0].closed


STAIRS_SUMMARY = {"episodes": 4, "success_rate": 0.5, "flip_rate": 0.25, "mean_return": 3.04,
                  "std_return": 4.6, "mean_climbed_fraction": 0.5625, "mean_time_to_goal_s": 25.0,
                  "mean_sq_gyro": 0.81234, "mean_episode_steps": 100.0}


def test_format_table_of_a_stairs_summary():
    assert format_table(STAIRS_SUMMARY, "scripted on standard") == "\n".join([
        "scripted on standard",
        "-" * 39,
        "episodes                             4",
        "success rate                      0.50",
        "flip rate                         0.25",
        "mean return                        3.0",
        "mean climbed fraction             0.56",
        "mean time to goal (s)            25.00",
        "mean squared gyro (rad/s)^2     0.8123",
    ])
    # no success at all: the time row stays, as "-"
    table = format_table({**STAIRS_SUMMARY, "mean_time_to_goal_s": None}, "t")
    assert "mean time to goal (s)                -" in table.splitlines()


def test_format_table_leaves_out_rows_a_plain_env_has_no_data_for():
    summary = {**STAIRS_SUMMARY, "success_rate": None, "mean_climbed_fraction": None, "mean_time_to_goal_s": None,
               "mean_sq_gyro": None}
    assert format_table(summary, "ddpg on Pendulum-v1") == "\n".join([
        "ddpg on Pendulum-v1", "-" * 23, "episodes             4", "flip rate         0.25", "mean return        3.0"])


def test_the_table_marks_seat_figures_at_an_unconverged_physics_step():
    summary = {**STAIRS_SUMMARY, "mean_comfort_av_mps2": 1.28, "max_seat_pitch_deg": 9.0}
    coarse = format_table(summary, "t", physics_dt_s=0.0025).splitlines()
    assert any(line.startswith("seat comfort a_v, ISO 2631-1 (m/s^2) *") for line in coarse)
    assert coarse[-1].startswith("* not converged at the 2.5 ms physics step")
    fine = format_table(summary, "t", physics_dt_s=0.00125)
    assert "*" not in fine and "seat comfort a_v, ISO 2631-1 (m/s^2)  " in fine


def test_the_table_says_what_its_tilt_and_margin_mean_and_shows_physics_failures():
    summary = {**STAIRS_SUMMARY, "max_tilt_deg": 38.2, "min_stability_margin_deg": -97.5,
               "physics_failure_rate": 0.0}
    table = format_table(summary, "t")
    assert "largest tilt (deg; climbable flights slope <= 39)" in table
    assert "min margin, instantaneous (deg; < 0 at pivots)" in table
    assert "physics failure" not in table  # none: no row
    assert "physics failure rate (diverged, not flips)" in format_table({**summary, "physics_failure_rate": 0.25}, "t")


def test_a_diverged_simulation_ends_the_episode_as_a_physics_failure_not_a_flip():
    """MuJoCo resets a state that blew up and carries on; the env must not: it ends the episode, neither a
    flip nor a goal, reward 0, and evaluation counts it apart."""
    import gymnasium as gym

    import flipper_rl

    env = gym.make(flipper_rl.ENV_ID)
    env.reset(seed=0)
    env.unwrapped.data.qvel[2] = 1e40  # a blown-up velocity, as an unintegrable robot file makes
    _, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert info["physics_failure"] and terminated and not truncated
    assert reward == 0.0 and not info["flipped"] and not info["goal_reached"]

    class Blowup:
        def reset(self, seed):
            pass

        def act(self, obs, base):
            base.data.qvel[2] = 1e40
            return np.zeros(2)

    summary, results = evaluate_env(gym.make(flipper_rl.ENV_ID), Blowup(), 2, seed=0)
    assert [r.physics_failure for r in results] == [True, True]
    assert summary["physics_failure_rate"] == 1.0 and summary["flip_rate"] == 0.0 and summary["success_rate"] == 0.0
    _, fine = evaluate_env(gym.make(flipper_rl.ENV_ID), _Flat(), 1, seed=0)
    assert fine[0].physics_failure is False


class _Flat:
    def reset(self, seed):
        pass

    def act(self, obs, base):
        return np.zeros(2)
