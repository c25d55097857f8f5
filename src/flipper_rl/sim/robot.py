"""The robot model: its MJCF, its dimensions, and physics accessors.

Everything that names a part of the robot lives here, so the task code reads
named quantities (pitch, flipper angles, belt speed) and never indexes MuJoCo
arrays itself.

The robot is compiled from a :class:`~flipper_rl.sim.robot_description.RobotDescription` (a TOML file,
``sim/robots/*.toml``) by :mod:`flipper_rl.sim.robot_mjcf`. Dimensions (metres, kilograms) of the
default, ``b-free`` (the constants below are its figures, for the terrain's own layout):

======================  =============================================
chassis origin          on the axle line, 0.101 m above flat ground
tracks                  0.9 m long (axles +-0.35 m, pulleys r 0.10 m),
                        0.12 m wide, centred at y = +-0.27 m
flippers                0.35 m pivot to tip, pulleys r 0.10 / 0.05 m,
                        pivots on the track axles, at y = +-0.37 m
overall                 1.6 m long with flippers flat, 0.81 m wide
masses                  chassis 40, seat 8, payload 22, tracks 2 x 4,
                        flipper pairs 2 x 3: 84 kg in all
centre of mass          0.25 m above the axles, 0.35 m above the ground
depth cameras           x = +-0.42 m, 0.6 m above the ground, 20 deg down
IMU                     0.1 m above the axle line, at the chassis centre
flipper servos          kp 3000 N m/rad, +-300 N m, joint damping 300 N m s/rad
                        per pair: no-load speed 1.0 rad/s (57 deg/s)
======================  =============================================

Sign convention: flipper angle 0 = horizontal (front pair pointing forward,
rear pair pointing backward); positive = tip raised; range -90..+90 deg. The
paper's "front +90 / rear -90" local minimum is front tips straight up and rear
tips straight down.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from flipper_rl.sim.robot_description import RobotDescription, load_robot
from flipper_rl.sim.robot_mjcf import BELT_SPEED_NOMINAL, robot_mjcf
from flipper_rl.sim.scalar import clip

_DEFAULT = load_robot()
FLIPPER_LIMIT_RAD = np.pi / 2
"""Flipper joint range is [-FLIPPER_LIMIT_RAD, +FLIPPER_LIMIT_RAD]."""
CHASSIS_HEIGHT_M = _DEFAULT.chassis_height_m
"""Height of the chassis origin (axle line) above flat ground at rest (default robot)."""
TRACK_HALF_LENGTH_M = _DEFAULT.track_half_length_m
"""Distance from the chassis origin to the front end of the tracks (default robot)."""
FLIPPER_LENGTH_M = _DEFAULT.flippers.length_m
"""Pivot-to-tip length of a flipper (default robot)."""
ROBOT_WIDTH_M = _DEFAULT.width_m
"""Width over the flippers (default robot; the terrain's narrowest flight leaves 0.1 m to spare)."""


def robot_xml(robot: str | RobotDescription | None = None) -> str:
    """The MJCF text of ``robot`` (a preset name, a TOML path or a description; default ``b-free``)."""
    return robot_mjcf(load_robot(robot))


def _names(view, count: int) -> set[str]:
    return {view(i).name for i in range(count)}


@dataclass
class RobotHandles:
    """Named views into a compiled model that contains the robot."""

    model: mujoco.MjModel
    data: mujoco.MjData
    belt_nominal: np.ndarray | None = None
    """surfacevel of the belt geoms at the nominal belt speed. Pass the values read from the freshly
    compiled model when the model is reused: set_belt_speed writes into the model, so a later
    RobotHandles would read a scaled copy as nominal and the speed would compound from reset to reset."""

    def __post_init__(self) -> None:
        m = self.model
        self.chassis_id = m.body("chassis").id
        self.root_qpos = m.joint("root").qposadr[0]
        self.root_qvel = m.joint("root").dofadr[0]
        # The flipper servos are the actuators named *_flipper, in the order robot_mjcf writes them: the
        # description's topology (flipper_rl.sim.flipper_topology), two pairs or four flippers.
        self.flipper_names = tuple(n for n in (m.actuator(i).name for i in range(m.nu)) if n.endswith("_flipper"))
        self.flipper_qpos = np.array([m.joint(n).qposadr[0] for n in self.flipper_names])
        self.flipper_qvel = np.array([m.joint(n).dofadr[0] for n in self.flipper_names])
        self.actuator_ids = np.array([m.actuator(n).id for n in self.flipper_names])
        self.gyro_adr = slice(m.sensor("imu_gyro").adr[0], m.sensor("imu_gyro").adr[0] + 3)
        self.accel_adr = slice(m.sensor("imu_accel").adr[0], m.sensor("imu_accel").adr[0] + 3)
        self.passenger_id = m.body("passenger").id
        # The seat servo exists only on robots whose seat pitches (RobotDescription.seat.mechanism).
        self.seat_actuator = m.actuator("seat_pitch").id if "seat_pitch" in _names(m.actuator, m.nu) else None
        self.seat_qpos = m.joint("seat_pitch").qposadr[0] if self.seat_actuator is not None else None
        belts = np.flatnonzero(np.any(m.geom_surfacevel != 0, axis=1))
        self.belt_geom_ids = belts
        if self.belt_nominal is None:
            self.belt_nominal = m.geom_surfacevel[belts].copy()
        self._belt_nominal = self.belt_nominal
        self._belt_speed = BELT_SPEED_NOMINAL
        # -1 for the left belts, +1 for the right (by the names robot_mjcf gives them), for skid steering
        self._belt_side = np.array([[-1.0 if "_left_" in m.geom(int(g)).name else
                                     (1.0 if "_right_" in m.geom(int(g)).name else 0.0)] for g in belts])

    # --- actuation -----------------------------------------------------------------------
    def set_belt_speed(self, speed_mps: float, turn: float = 0.0) -> None:
        """Run all belts (tracks and flippers) at ``speed_mps`` (forward positive); with ``turn`` (> 0: to
        the left) the right belts at (1 + turn) and the left at (1 - turn) of it (skid steering)."""
        self._belt_speed = float(speed_mps)
        self.model.flg_surfacevel = 1
        scaled = self._belt_nominal * (speed_mps / BELT_SPEED_NOMINAL)
        self.model.geom_surfacevel[self.belt_geom_ids] = scaled if turn == 0.0 else scaled * (
            1.0 + turn * self._belt_side)

    def set_seat_target(self, angle_rad: float) -> None:
        """Seat servo set-point (rad, positive = front of the seat down); robots with a pitching seat only."""
        self.data.ctrl[self.seat_actuator] = angle_rad

    @property
    def seat_pitch_rad(self) -> float:
        """Seat angle relative to the chassis (0 on a fixed seat)."""
        return 0.0 if self.seat_qpos is None else float(self.data.qpos[self.seat_qpos])

    @property
    def belt_speed_mps(self) -> float:
        """Belt speed the belts run at now (m/s)."""
        return self._belt_speed

    def set_flipper_targets(self, angles_rad: np.ndarray) -> None:
        """Servo set-points in radians, one per flipper servo (:attr:`flipper_names`: front pair, rear pair)."""
        self.data.ctrl[self.actuator_ids] = angles_rad

    # --- state ---------------------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        """Chassis origin in the world (m)."""
        return self.data.qpos[self.root_qpos : self.root_qpos + 3]

    @property
    def quat(self) -> np.ndarray:
        """Chassis orientation quaternion (w, x, y, z)."""
        return self.data.qpos[self.root_qpos + 3 : self.root_qpos + 7]

    @property
    def rotation(self) -> np.ndarray:
        """Chassis rotation matrix, body axes as columns."""
        return self.data.xmat[self.chassis_id].reshape(3, 3)

    @property
    def pitch_rad(self) -> float:
        """Nose-up pitch of the chassis (rad): positive when climbing."""
        fwd = self.rotation[:, 0]
        return float(np.arctan2(fwd[2], np.hypot(fwd[0], fwd[1])))

    @property
    def tilt_rad(self) -> float:
        """Angle between the chassis up axis and the world up axis (rad)."""
        return float(np.arccos(clip(float(self.data.xmat[self.chassis_id, 8]), -1.0, 1.0)))

    @property
    def flipper_angles_rad(self) -> np.ndarray:
        """Measured flipper angles, radians, one per flipper servo (:attr:`flipper_names`)."""
        return self.data.qpos[self.flipper_qpos].copy()

    @property
    def gyro(self) -> np.ndarray:
        """Noise-free angular velocity at the IMU, body frame (rad/s)."""
        return self.data.sensordata[self.gyro_adr].copy()

    @property
    def accel(self) -> np.ndarray:
        """Noise-free specific force at the IMU, body frame (m/s^2); +9.81 on z at rest."""
        return self.data.sensordata[self.accel_adr].copy()

    def place(self, x_m: float, y_m: float, yaw_rad: float, flipper_rad=0.0, z_m: float = 0.0,
              chassis_height_m: float = CHASSIS_HEIGHT_M, roll_rad: float = 0.0) -> None:
        """Put the robot at rest on flat ground of height ``z_m`` at (x, y) facing ``yaw_rad``
        (``chassis_height_m``: its axle height at rest, :attr:`RobotDescription.chassis_height_m`), its
        flippers at ``flipper_rad`` (one angle for all, or one per servo).

        ``roll_rad``: the ground is a plane through (x, y, z_m) rolled by it about x (a side slope): the robot
        is turned by ``yaw_rad`` within that plane and set ``chassis_height_m`` off it along its normal.
        """
        d = self.data
        if roll_rad == 0.0:  # level ground: the pose as it always was, to the bit
            d.qpos[self.root_qpos : self.root_qpos + 3] = (x_m, y_m, z_m + chassis_height_m)
            d.qpos[self.root_qpos + 3 : self.root_qpos + 7] = (
                np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2),
            )
        else:
            normal = np.array([0.0, -np.sin(roll_rad), np.cos(roll_rad)])
            d.qpos[self.root_qpos : self.root_qpos + 3] = np.array([x_m, y_m, z_m]) + chassis_height_m * normal
            quat = np.zeros(4)
            # the yaw about the vertical first, then the roll about world x: heading within the slope's plane
            mujoco.mju_mulQuat(quat, np.array([np.cos(roll_rad / 2), np.sin(roll_rad / 2), 0.0, 0.0]),
                               np.array([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)]))
            d.qpos[self.root_qpos + 3 : self.root_qpos + 7] = quat
        d.qvel[:] = 0.0
        d.qpos[self.flipper_qpos] = flipper_rad
        self.set_flipper_targets(np.asarray(flipper_rad))
