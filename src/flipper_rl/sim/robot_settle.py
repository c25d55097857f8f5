"""Whether the physics step can integrate a robot: a short settle on flat ground, at load time.

Every field of a :class:`~flipper_rl.sim.robot_schema.RobotDescription` is range-checked on its own,
but some in-range combinations are more than MuJoCo's step can integrate. Measured: flipper servos
with damping 1e-6 N m s/rad (a no-load speed of torque / damping, 3e8 rad/s) whip the flippers round
at 24-100 rad/s and throw the chassis about; kp 1e6 with a 1e5 N m torque limit, or on 10 g flippers,
throws the chassis at 34-61 m/s. In an episode either reads as a flip. :func:`check_integrable`
compiles the robot on a flat floor with the env's solver settings, holds the flippers flat, swings
them 45 degrees up, down and back, for :data:`SETTLE_S` of simulated time, and refuses the robot if
anything goes non-finite or a speed passes its limit.

The result is cached per machine and payload (:func:`_key`) and time step: a robot is settled once
per process (about 10-20 ms, compile included). This module sits above
:mod:`flipper_rl.sim.robot_schema` and :mod:`flipper_rl.sim.robot_mjcf` and below
:mod:`flipper_rl.sim.robot_description`, whose :func:`~flipper_rl.sim.robot_description.load_robot`
calls it; it imports MuJoCo only when a settle runs.
"""

from __future__ import annotations

import math

import numpy as np

from flipper_rl.sim.robot_mjcf import robot_mjcf
from flipper_rl.sim.robot_schema import RobotDescription

SETTLE_S = 0.5
"""Simulated time of the settle (s)."""
SETTLE_TIMESTEP_S = 0.0025
"""Physics step of the settle: the env's default ``physics_dt_s``."""
SWING_DEG = 45.0
"""How far the settle swings the flippers up and down (degrees from flat)."""
MAX_SPEED_MPS = 5.0
"""A chassis at rest on flat ground that moves faster than this (m/s) has blown up."""
MAX_TRAVEL_PER_STEP = 0.05
"""The most a joint may move in one physics step (rad, or m for the cushion): 20 rad/s at 2.5 ms. A
flipper turning faster (its tip 1.8 cm a step) runs through contacts; the shipped robots reach 1 rad/s."""
FLAT_FLOOR = """<mujoco model="settle">
  <!-- The env's solver settings (sim/scene.py's SCENE_TEMPLATE). -->
  <option timestep="{timestep}" integrator="implicitfast" cone="elliptic" impratio="1"
          iterations="50" ls_iterations="20"/>
  <include file="robot.xml"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1" contype="1" conaffinity="2" condim="3" friction="1 0.005 0.0001"/>
  </worldbody>
</mujoco>
"""


def _key(d: RobotDescription) -> tuple:
    """What the settle depends on: the machine (its fingerprint) and what the fingerprint leaves out
    but the physics feels (the passenger's mass and the seat cushion)."""
    s = d.seat
    return d.fingerprint(), d.passenger.mass_kg, s.cushion_hz, s.cushion_damping_ratio


def check_integrable(d: RobotDescription, timestep_s: float = SETTLE_TIMESTEP_S) -> None:
    """Refuse a robot whose masses and servo gains the physics step cannot integrate.

    Raises:
        ValueError: The settle went non-finite or too fast, naming the robot, what blew up and the
            servo gains and masses (the usual causes).
    """
    problem = _settle(d, _key(d), float(timestep_s))
    if problem:
        sv, f = d.servos, d.flippers
        raise ValueError(
            f"robot {d.name!r} cannot be simulated at a {timestep_s * 1000:g} ms physics step: {problem} within "
            f"{SETTLE_S:g} s on flat ground, the flippers swinging +-{SWING_DEG:g} deg; check the servo gains "
            f"(servos.kp_nm_per_rad={sv.kp_nm_per_rad!r}, "
            f"damping_nms_per_rad={sv.damping_nms_per_rad!r}, armature={sv.armature!r}, torque_nm={sv.torque_nm!r}) "
            f"against the masses (flippers.pair_mass_kg={f.pair_mass_kg!r}, passenger.mass_kg={d.passenger.mass_kg!r})")


_RESULTS: dict[tuple, str] = {}
"""What each settled robot's settle found, by :func:`_key` and time step ('' = it settled)."""


def _settle(d: RobotDescription, key: tuple, timestep_s: float) -> str:
    """'' if the robot settles, else what went wrong; cached by ``(key, timestep_s)``."""
    if (key, timestep_s) not in _RESULTS:
        _RESULTS[key, timestep_s] = _run(d, timestep_s)
    return _RESULTS[key, timestep_s]


def _run(d: RobotDescription, timestep_s: float) -> str:
    """The settle itself (200 steps of the robot alone on a plane, about 10 ms with the compile)."""
    import mujoco  # here: reading a robot file (robot_description imports this module) needs no MuJoCo

    from flipper_rl.sim.divergence import physics_failed

    try:
        model = mujoco.MjModel.from_xml_string(FLAT_FLOOR.format(timestep=timestep_s),
                                               {"robot.xml": robot_mjcf(d).encode()})
    except ValueError as exc:  # in range field by field, and still no model (a mass below MuJoCo's mjMINVAL)
        return f"MuJoCo does not compile it ({' '.join(str(exc).split())})"
    model.geom_surfacevel[:] = 0.0  # belts still
    data = mujoco.MjData(model)
    flippers = [model.actuator(servo.name).id for servo in d.flipper_servos]
    steps = int(round(SETTLE_S / timestep_s))
    # a quarter each: flat, both pairs up, both down, flat again (the servos must move, not only hold)
    targets = [0.0, math.radians(SWING_DEG), -math.radians(SWING_DEG), 0.0]
    limit = MAX_TRAVEL_PER_STEP / timestep_s
    for i in range(steps):
        data.ctrl[flippers] = targets[4 * i // steps]
        mujoco.mj_step(model, data)
        # MuJoCo resets a state that blew up to a finite one: its warning, not the state, says so
        if physics_failed(data) or not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            return f"the simulation diverged (a non-finite or huge state) after {(i + 1) * timestep_s:.3f} s"
        speed = float(np.linalg.norm(data.qvel[:3]))
        if speed > MAX_SPEED_MPS:
            return f"the chassis reached {speed:.3g} m/s (allowed: {MAX_SPEED_MPS:g})"
        worst = int(np.argmax(np.abs(data.qvel[3:]))) + 3
        if abs(data.qvel[worst]) > limit:
            joint = int(model.dof_jntid[worst])
            unit = "m/s" if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE else "rad/s"
            return (f"joint {model.joint(joint).name!r} reached {abs(data.qvel[worst]):.3g} {unit} (allowed: "
                    f"{limit:g}, {MAX_TRAVEL_PER_STEP:g} a step)")
    return ""
