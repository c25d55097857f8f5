"""The driver who steers the chair along the centre line: the law's signs and bounds, the belts it sets,
and that it keeps a chair started askew on its terrain where nobody steering does not."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import run_episode
from flipper_rl.envs.steering import MAX_TURN, centre_line_turn


def test_the_driver_turns_back_towards_the_centre_line_and_along_it():
    assert centre_line_turn(0.0, 0.0) == 0.0
    assert centre_line_turn(0.3, 0.0) < 0 < centre_line_turn(-0.3, 0.0)  # left of it: turn right
    assert centre_line_turn(0.0, 0.2) < 0 < centre_line_turn(0.0, -0.2)  # heading left: turn right
    assert centre_line_turn(5.0, 1.5) == -MAX_TURN


@given(y=st.floats(-1e6, 1e6), yaw=st.floats(-1e3, 1e3))
def test_the_turn_is_always_finite_and_bounded(y, yaw):
    turn = centre_line_turn(y, yaw)
    assert math.isfinite(turn) and abs(turn) <= MAX_TURN


def test_a_turn_runs_the_right_belts_faster_and_the_left_slower():
    env = gym.make(flipper_rl.ENV_ID, robot="tracked-chair")
    env.reset(seed=0)
    robot = env.unwrapped.robot
    robot.set_belt_speed(0.2)
    straight = robot.model.geom_surfacevel[robot.belt_geom_ids].copy()
    robot.set_belt_speed(0.2, turn=0.25)
    turned = robot.model.geom_surfacevel[robot.belt_geom_ids]
    names = [robot.model.geom(int(g)).name for g in robot.belt_geom_ids]
    for name, a, b in zip(names, straight, turned, strict=True):
        assert np.allclose(b, a * (1.25 if "_right_" in name else 0.75)), name
    env.close()


def test_steering_is_checked_by_name():
    with pytest.raises(ValueError, match="steering"):
        gym.make(flipper_rl.ENV_ID, steering="left")


def test_a_chair_started_askew_stays_on_the_centre_line_only_with_the_driver():
    def largest_offset_m(steering: str) -> float:
        env = gym.make(flipper_rl.ENV_ID, terrain="standard", start_yaw_jitter_deg=25.0, steering=steering)
        factory, _ = controller_factory("scripted", flipper_rl.ENV_ID)
        offsets_m = []
        robot = env.unwrapped
        run_episode(env, factory(4), 4, on_step=lambda *_: offsets_m.append(abs(float(robot.robot.position[1]))))
        env.close()
        return max(offsets_m)

    offsets = {steering: largest_offset_m(steering) for steering in ("none", "centre-line")}
    assert offsets["centre-line"] < 0.5 * offsets["none"], offsets
