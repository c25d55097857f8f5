"""Privileged state: what the simulator knows and a real robot's sensors do not.

For training only (an asymmetric critic, Pinto et al. 2018): with
``FlipperStairsEnv(privileged=True)`` the observation gains a ``privileged`` entry,
which actors never see (:func:`flipper_rl.agents.networks.build_actor` drops it),
so a deployed policy needs none of it. The vector, float32, in this order:

| index | name | units |
|---|---|---|
| 0-2 | chassis position relative to the start of the current obstacle (x forward, y, z up) | m |
| 3-5 | roll, pitch (nose up positive), yaw | rad |
| 6-8 | chassis linear velocity, body frame | m/s |
| 9-11 | chassis angular velocity, body frame (noise-free) | rad/s |
| 12-13 | flipper angles, front and rear pair | rad |
| 14-15 | flipper angular velocities, front and rear pair | rad/s |
| 16-19 | the obstacle: rise (negative going down), tread, number of steps, friction | m, m, -, - |
| 20 | forward distance from the chassis centre to the end of the obstacle | m |
| 21 | forward distance from the chassis centre to the goal line | m |
| 22 | height of the chassis origin above the floor beneath it (one-track step: the two sides' mean) | m |

On a four-flipper robot (:mod:`~flipper_rl.sim.flipper_topology`) entries 12-19 are the four flippers'
angles (front-left, front-right, rear-left, rear-right), then their rates, and every later entry moves
up by 4 (27 in all; :func:`privileged_fields` names them): the vector has what the robot has.

The current obstacle is the first :class:`~flipper_rl.sim.terrain.base.Feature` of the terrain whose end
the rear of the tracks has not passed (the last one once all are passed). On a flight of stairs
up (:class:`StairSpec`) it is the flight: its start is the foot of the first riser, its end the
top edge, a tread's depth past the last riser; a ramp has 0 steps and its length as tread.

On ground that differs left and right the entries keep their meaning in course coordinates: on a flight
met at an angle (:mod:`~flipper_rl.sim.terrain.angled`) x and the distances run across the risers and the
yaw is the heading off square; on a step under one track (:mod:`~flipper_rl.sim.terrain.one_side`) the
obstacle is a curb up, then down (rise +-h); on a side slope (:mod:`~flipper_rl.sim.terrain.side_slope`)
the obstacle is the slope's run (rise 0, 0 steps, its length as tread); on a rough patch
(:mod:`~flipper_rl.sim.terrain.rough`) it is the patch (0 steps, the bumps' amplitude as rise, their
wavelength as tread) and the height above the floor is over the heightfield's surface under the chassis
origin (one point: the bumps under the tracks are in neither entry). The roll (index 3) is what tells
these terrains apart.

Every entry is clipped to +-:data:`PRIVILEGED_BOUND` (the observation space's bounds).
"""

from __future__ import annotations

import numpy as np

from flipper_rl.sim.privileged_fields import (  # noqa: F401 (the entries' names, re-exported: they live apart)
    OBSTACLE_FIELDS,
    PRIVILEGED_FIELDS,
    privileged_fields,
    privileged_keep,
)
from flipper_rl.sim.robot import TRACK_HALF_LENGTH_M, RobotHandles
from flipper_rl.sim.terrain.base import Feature

PRIVILEGED_BOUND = 100.0
"""Every entry is clipped to +-this (all are far inside it in a sane episode)."""


def current_feature(terrain, x_rear_m: float) -> Feature:
    """The obstacle whose end the rear of the tracks (at course x ``x_rear_m``) has not passed."""
    features = terrain.features()
    return next((f for f in features if x_rear_m < f.x_end), features[-1])


def privileged_state(robot: RobotHandles, terrain) -> np.ndarray:
    """The privileged vector (see the module docstring) of the robot on ``terrain``."""
    pos = robot.position
    rot = robot.rotation
    roll = np.arctan2(rot[2, 1], rot[2, 2])
    yaw = np.arctan2(rot[1, 0], rot[0, 0])
    qvel = robot.data.qvel
    lin_world = qvel[robot.root_qvel: robot.root_qvel + 3]
    ang_body = qvel[robot.root_qvel + 3: robot.root_qvel + 6]  # free joint: angular part is in the body frame
    feature = current_feature(terrain, float(pos[0]) - TRACK_HALF_LENGTH_M)
    values = np.concatenate([
        [pos[0] - feature.x_start, pos[1], pos[2]],
        [roll, robot.pitch_rad, yaw],
        rot.T @ lin_world, ang_body,
        robot.flipper_angles_rad, qvel[robot.flipper_qvel],
        [feature.rise_m, feature.tread_m, feature.num_steps, terrain.friction],
        [feature.x_end - pos[0], terrain.goal_x - pos[0],
         pos[2] - terrain.floor_height(float(pos[0]), float(pos[1]))],
    ])
    return np.clip(values, -PRIVILEGED_BOUND, PRIVILEGED_BOUND).astype(np.float32)
