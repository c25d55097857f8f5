"""What the stairs env reports after a reset and after each step: the observation and the info dict.

The observation layout is the table in :class:`~flipper_rl.envs.flipper.FlipperStairsEnv`; the env
(:mod:`flipper_rl.envs.flipper`) keeps the physics, the reward and the episode rules.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from flipper_rl.depth_codec import DEPTH_MAX_M
from flipper_rl.sim.flipper_topology import PAIR_NAMES
from flipper_rl.sim.privileged import PRIVILEGED_BOUND, privileged_fields
from flipper_rl.sim.robot import FLIPPER_LIMIT_RAD, RobotHandles
from flipper_rl.sim.scalar import clip
from flipper_rl.sim.sensors import DepthCameraSpec
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.stairs import StairSpec

FRAMES = 4
"""Frames per camera in an observation, and IMU samples averaged (the paper's 4 x 0.25 s)."""


def observation_space(camera: DepthCameraSpec, imu_bound: np.ndarray, proprioception: bool,
                      privileged: bool, flippers: tuple[str, ...] = PAIR_NAMES) -> spaces.Dict:
    """The env's Dict observation space (the table in :class:`~flipper_rl.envs.flipper.FlipperStairsEnv`)
    for a robot with the flipper servos ``flippers`` (their names; two pairs by default)."""
    depth_box = spaces.Box(0.0, DEPTH_MAX_M, (FRAMES, camera.height_px, camera.width_px), np.float32)
    obs = {
        "front_depth": depth_box,
        "back_depth": depth_box,
        "imu": spaces.Box(-imu_bound, imu_bound, (6,), np.float32),
    }
    if proprioception:
        obs["proprio"] = spaces.Box(-1.0, 1.0, (2 * len(flippers),), np.float32)
    if privileged:
        size = len(privileged_fields(flippers))
        obs["privileged"] = spaces.Box(-PRIVILEGED_BOUND, PRIVILEGED_BOUND, (size,), np.float32)
    return spaces.Dict(obs)


class SensorStacks:
    """The last :data:`FRAMES` depth frames of each camera and IMU readings, oldest first.

    Args:
        front: First front depth frame (height_px, width_px), m.
        back: First back depth frame, m.
        imu: First IMU reading (6,): gyro (rad/s), specific force (m/s^2).
    """

    def __init__(self, front: np.ndarray, back: np.ndarray, imu: np.ndarray) -> None:
        # After a reset all slots hold the first reading, so the first observation has full stacks.
        self.front = np.repeat(front[None], FRAMES, axis=0)
        self.back = np.repeat(back[None], FRAMES, axis=0)
        self.imu = np.repeat(imu[None], FRAMES, axis=0)

    def push(self, front: np.ndarray, back: np.ndarray, imu: np.ndarray) -> None:
        """Drop the oldest reading of each stack and append the new one (shifted in place)."""
        for stack, new in ((self.front, front), (self.back, back), (self.imu, imu)):
            stack[:-1] = stack[1:]
            stack[-1] = new

    def observation(self, proprio: np.ndarray | None = None,
                    privileged: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The observation dict: copies of the depth stacks, the IMU mean, and the optional entries."""
        obs = {
            "front_depth": self.front.copy(),
            "back_depth": self.back.copy(),
            "imu": _mean_rows(self.imu),
        }
        if proprio is not None:
            obs["proprio"] = proprio
        if privileged is not None:
            obs["privileged"] = privileged
        return obs


def _mean_rows(stack: np.ndarray) -> np.ndarray:
    """``stack.mean(axis=0).astype(np.float32)`` of a float32 stack, the same floats: the two calls numpy's
    mean makes (the sum along axis 0, then the division by the count as an ``intp``), without its Python
    wrappers."""
    total = np.add.reduce(stack, axis=0)
    return np.true_divide(total, np.intp(stack.shape[0]), out=total, casting="unsafe")


def proprio_vector(robot: RobotHandles, prev_action: np.ndarray) -> np.ndarray:
    """The ``proprio`` entry: flipper angles / 90 deg, then the previous action's flipper targets, clipped to
    [-1, 1] (one of each per flipper servo)."""
    angles = robot.flipper_angles_rad / FLIPPER_LIMIT_RAD
    return np.clip(np.concatenate([angles, prev_action]), -1.0, 1.0).astype(np.float32)


def flip_direction(rotation: np.ndarray) -> str:
    """Which way the chassis went over: its up axis (column 2 of ``rotation``) leans back, forward or sideways."""
    up = rotation[:, 2]
    if abs(up[1]) > abs(up[0]):
        return "side"
    return "back" if up[0] < 0 else "nose"


def flip_axis(rotation: np.ndarray) -> str:
    """Which angle took the chassis over: ``"roll"`` or ``"pitch"``, whatever its heading.

    Pitch is the elevation of the chassis' forward axis (column 0 of ``rotation``), roll that of its
    lateral axis (column 1); the tilt the flip test reads is the angle of the up axis from the vertical,
    and since the three axes' vertical components make a unit vector, sin(tilt) >= each elevation's
    sine: the tilt passes the flip limit no later than either angle does. An episode ends the first step
    it passes, so no earlier step had roll or pitch past the limit; at that step the angle that passed it
    (or, where the tilt passed it by both together, the larger) names the flip. Unlike
    :func:`flip_direction` (world axes: a heading at 45 deg blurs it) it follows the robot's own axes.
    """
    return "roll" if abs(rotation[2, 1]) > abs(rotation[2, 0]) else "pitch"


def step_info(robot: RobotHandles, terrain: StairSpec | CourseSpec, start_z_m: float, sq_gyro: np.ndarray,
              terms: dict[str, float], progress_m: float, time_s: float, tilt_rad: float | None = None
              ) -> dict[str, Any]:
    """The info dict of a reset or a step.

    Args:
        robot: The robot, after the step.
        terrain: The episode's terrain.
        start_z_m: Height of the chassis centre at the start of the episode (m).
        sq_gyro: Mean squared gyro of the step per axis ((rad/s)^2).
        terms: The reward terms (:data:`~flipper_rl.sim.rewards.TERMS`).
        progress_m: Forward progress of the step along x (m).
        time_s: Episode time after the step (s).
        tilt_rad: Tilt already measured for the flip test; None reads it from ``robot``.
    """
    pos = robot.position
    if isinstance(terrain, StairSpec):
        climbed = (pos[2] - start_z_m) / terrain.height_m
    else:  # a course may go down: the share of the way to the goal line
        climbed = terrain.progress(float(pos[0]))
    info = {f"reward_{k}": v for k, v in terms.items()}
    info.update(
        x_m=float(pos[0]), z_m=float(pos[2]), progress_m=float(progress_m),
        pitch_rad=robot.pitch_rad, tilt_rad=robot.tilt_rad if tilt_rad is None else tilt_rad,
        flipper_angles_rad=robot.flipper_angles_rad,
        climbed_fraction=float(clip(climbed, 0.0, 1.0)),
        sq_gyro=float(sq_gyro.sum()), time_s=time_s,
        flipped=terms["flip"] != 0.0, goal_reached=terms["goal"] != 0.0,
        flip_direction=flip_direction(robot.rotation) if terms["flip"] != 0.0 else None,
        flip_axis=flip_axis(robot.rotation) if terms["flip"] != 0.0 else None,
        stairs=terrain, terrain=terrain, terrain_kind=terrain.kind,
    )
    return info
