"""Episode rules of FlipperStairs-v0: where the goal starts and at what tilt the robot has flipped."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import flipper_rl
from flipper_rl.sim.rewards import TERMS
from flipper_rl.sim.robot import CHASSIS_HEIGHT_M

FLIP_PENALTY = 777.0
GOAL_REWARD = 42.0
"""Distinctive values: the rewards must come from the env's arguments."""


def _env(**kwargs) -> gym.Env:
    """The registered env with stopped belts (the robot stays where it is put)."""
    return gym.make(flipper_rl.ENV_ID, belt_speed_mps=0.0, flip_penalty=FLIP_PENALTY, goal_reward=GOAL_REWARD,
                    **kwargs)


def _put(env: gym.Env, x_m: float, y_m: float, z_m: float, axis=(1.0, 0.0, 0.0), angle_rad: float = 0.0):
    """Set the chassis pose at rest: origin (x, y, z), turned by ``angle_rad`` about ``axis`` (world).

    Args:
        env: A reset env.
        x_m: Chassis origin x (m).
        y_m: Chassis origin y (m).
        z_m: Chassis origin z (m).
        axis: Rotation axis of the orientation.
        angle_rad: Rotation angle; the chassis up axis then makes this angle with the vertical
            when ``axis`` is horizontal.
    """
    base = env.unwrapped
    robot = base.robot
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    base.data.qpos[robot.root_qpos: robot.root_qpos + 3] = (x_m, y_m, z_m)
    base.data.qpos[robot.root_qpos + 3: robot.root_qpos + 7] = (np.cos(angle_rad / 2), *(np.sin(angle_rad / 2) * axis))
    base.data.qvel[:] = 0.0


def _step(env: gym.Env):
    _, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert not truncated
    return reward, terminated, info


# --- goal -----------------------------------------------------------------------------------


def test_past_the_goal_line_on_the_floor_beside_the_flight_is_no_goal():
    env = _env()
    env.reset(seed=0)
    stairs = env.unwrapped.stairs
    # Beside the flight (its half width is 0.8 m, the robot's 0.405 m), at floor level.
    _put(env, stairs.goal_x + 0.3, stairs.width_m / 2 + 0.8, CHASSIS_HEIGHT_M)
    for _ in range(2):
        _, terminated, info = _step(env)
        assert info["x_m"] > stairs.goal_x and info["z_m"] < stairs.height_m
        assert not terminated and not info["goal_reached"] and info["reward_goal"] == 0.0


@pytest.mark.parametrize("offset_m, reached", [(-0.03, False), (0.03, True)])
def test_goal_line_on_the_landing(offset_m, reached):
    """On the landing the goal is reached once the chassis centre is at or past the goal line."""
    env = _env()
    env.reset(seed=0)
    stairs = env.unwrapped.stairs
    _put(env, stairs.goal_x + offset_m, 0.0, stairs.height_m + CHASSIS_HEIGHT_M)
    reward, terminated, info = _step(env)
    assert (info["x_m"] >= stairs.goal_x) == reached, "the robot stayed on its side of the line"
    assert info["z_m"] > stairs.height_m
    assert terminated == reached and info["goal_reached"] == reached
    if reached:
        assert reward == GOAL_REWARD and info["reward_goal"] == GOAL_REWARD
        assert all(info[f"reward_{t}"] == 0.0 for t in TERMS if t != "goal")
    else:
        assert info["reward_goal"] == 0.0


# --- flip -----------------------------------------------------------------------------------


@pytest.mark.parametrize("flip_tilt_deg", [30.0, 60.0, 90.0, 150.0])
@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 1.0, 0.0)], ids=["roll", "pitch", "both"])
@pytest.mark.parametrize("margin_deg, flipped", [(-1.0, False), (1.0, True)])
def test_flip_threshold(flip_tilt_deg, axis, margin_deg, flipped):
    """Tilted 1 deg under ``flip_tilt_deg`` the episode goes on; 1 deg over, it ends with the penalty.

    The robot is put in the air at rest, well above the floor: it falls 0.3 m during the step
    without touching anything, so its tilt stays the one it was given.
    """
    env = _env(flip_tilt_deg=flip_tilt_deg)
    env.reset(seed=0)
    tilt_rad = np.radians(flip_tilt_deg + margin_deg)
    _put(env, 0.0, 0.0, 3.0, axis, tilt_rad)
    reward, terminated, info = _step(env)
    assert info["tilt_rad"] == pytest.approx(tilt_rad, abs=np.radians(0.1))
    assert terminated == flipped and info["flipped"] == flipped
    if flipped:
        assert reward == -FLIP_PENALTY and info["reward_flip"] == -FLIP_PENALTY
        assert all(info[f"reward_{t}"] == 0.0 for t in TERMS if t != "flip")
    else:
        assert info["reward_flip"] == 0.0


def test_flip_wins_over_goal():
    """Upside down past the goal line and above the landing: a flip, not a goal."""
    env = _env()
    env.reset(seed=0)
    stairs = env.unwrapped.stairs
    _put(env, stairs.goal_x + 0.1, 0.0, stairs.height_m + 1.5, (1.0, 0.0, 0.0), np.radians(120.0))
    reward, terminated, info = _step(env)
    assert info["x_m"] >= stairs.goal_x and info["z_m"] > stairs.height_m
    assert terminated and info["flipped"] and not info["goal_reached"]
    assert reward == -FLIP_PENALTY and info["reward_goal"] == 0.0


def test_level_in_the_air_above_the_goal_is_a_goal_not_a_flip():
    """Control for the test above: the same place, level, is a goal."""
    env = _env()
    env.reset(seed=0)
    stairs = env.unwrapped.stairs
    _put(env, stairs.goal_x + 0.1, 0.0, stairs.height_m + 1.5)
    reward, terminated, info = _step(env)
    assert terminated and info["goal_reached"] and not info["flipped"] and reward == GOAL_REWARD
