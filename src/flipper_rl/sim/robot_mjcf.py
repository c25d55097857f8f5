"""Compile a :class:`~flipper_rl.sim.robot_description.RobotDescription` to the robot's MJCF.

The layout is the one documented in :mod:`flipper_rl.sim.robot`: a chassis on a free joint, tracks as
conveyor belts (``surfacevel``, see ``shared/reference/simulation-findings.md``: a box between the
axles plus pulley cylinders), flipper pairs on through-axles, two depth cameras, an IMU site. The
passenger is a body of its own (welded to the seat, or to a pitching seat body), so that the env
can change its mass and centre of mass per episode without recompiling.

surfacevel is written for the nominal belt speed ``BELT_SPEED_NOMINAL``; the env rescales it.
Signs (measured, see tests/test_model.py): a box belt's linear part -v; pulley cylinders given by
``fromto`` along +y turn at -v / r; flipper plates carry +-v along the plate (top forward).
"""

from __future__ import annotations

import math

from flipper_rl.sim.flipper_topology import SIDES, FlipperServo
from flipper_rl.sim.robot_schema import RobotDescription

BELT_SPEED_NOMINAL = 0.2
"""Belt speed (m/s) for which the compiled surfacevel values are written."""
PASSENGER_HALF_SIZE_M = (0.16, 0.17, 0.16)
"""Half sizes of the box that stands for the passenger's inertia and its picture."""


def _f(x: float) -> str:
    return f"{x:.6g}"


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _box_inertia(mass_kg: float, half: tuple[float, float, float]) -> tuple[float, float, float]:
    a, b, c = (2 * h for h in half)
    return (mass_kg * (b * b + c * c) / 12, mass_kg * (a * a + c * c) / 12, mass_kg * (a * a + b * b) / 12)


def _flipper_body(d: RobotDescription, servo: FlipperServo) -> str:
    """The body of one flipper servo's hinge (a pair, or one flipper): pivot and tip pulleys and the two
    belt plates of each flipper it carries. Every flipper's geoms (names, sizes, masses) are the same
    whichever topology carries it."""
    t, f, v = d.tracks, d.flippers, BELT_SPEED_NOMINAL
    r1, r2, length = t.pulley_radius_m, f.tip_radius_m, f.length_m
    front = servo.end == "front"
    sx = 1.0 if front else -1.0
    phi = math.asin((r1 - r2) / length)  # outer tangent's angle to the pivot-tip line
    half_plate = math.sqrt(length**2 - (r1 - r2) ** 2) / 2
    # Plate centre: midpoint of the tangent points, moved inward by the plate's half thickness.
    xm = (r1 * math.sin(phi) + length + r2 * math.sin(phi)) / 2 - 0.005 * math.sin(phi)
    zm = (r1 * math.cos(phi) + r2 * math.cos(phi)) / 2 - 0.005 * math.cos(phi)
    y0, y1 = d.flipper_y_m - f.width_m / 2, d.flipper_y_m + f.width_m / 2
    name = servo.end
    axis = "0 -1 0" if front else "0 1 0"
    pulley_mass, tip_mass, plate_mass = 0.2 * f.pair_mass_kg, 0.1 * f.pair_mass_kg, 0.1 * f.pair_mass_kg
    deg = math.degrees(phi) * sx
    plate = _vec(half_plate, f.width_m / 2, 0.005)
    lim = d.servos.limit_deg
    geoms = []
    for side in servo.sides:
        sy = SIDES[side]
        ya, yb = (y0, y1) if sy > 0 else (-y1, -y0)
        yc = sy * d.flipper_y_m
        geoms += [
            f'<geom name="{name}_{side}_pivot" class="belt" type="cylinder" size="{_f(r1)}" '
            f'fromto="0 {_f(ya)} 0 0 {_f(yb)} 0" mass="{_f(pulley_mass)}" surfacevel="0 0 0 0 0 {_f(-v / r1)}"/>',
            f'<geom name="{name}_{side}_tip" class="belt" type="cylinder" size="{_f(r2)}" '
            f'fromto="{_f(sx * length)} {_f(ya)} 0 {_f(sx * length)} {_f(yb)} 0" mass="{_f(tip_mass)}" '
            f'surfacevel="0 0 0 0 0 {_f(-v / r2)}"/>',
            f'<geom name="{name}_{side}_top" class="belt" type="box" size="{plate}" '
            f'pos="{_vec(sx * xm, yc, zm)}" euler="0 {_f(deg)} 0" mass="{_f(plate_mass)}" '
            f'surfacevel="{_f(v)} 0 0 0 0 0"/>',
            f'<geom name="{name}_{side}_bottom" class="belt" type="box" size="{plate}" '
            f'pos="{_vec(sx * xm, yc, -zm)}" euler="0 {_f(-deg)} 0" mass="{_f(plate_mass)}" '
            f'surfacevel="{_f(-v)} 0 0 0 0 0"/>',
        ]
    inner = "\n        ".join(geoms)
    return (f'<body name="{servo.body}" pos="{_f(sx * t.axle_spacing_m / 2)} 0 0">\n'
            f'        <joint name="{servo.name}" type="hinge" axis="{axis}" range="{_f(-lim)} {_f(lim)}" '
            f'damping="{_f(d.servos.damping_nms_per_rad)}" armature="{_f(d.servos.armature)}"/>\n'
            f'        {inner}\n      </body>')


def _tracks(d: RobotDescription) -> str:
    t, v = d.tracks, BELT_SPEED_NOMINAL
    half_axle, r = t.axle_spacing_m / 2, t.pulley_radius_m
    belt_mass, pulley_mass = 0.75 * t.mass_kg, 0.125 * t.mass_kg
    out = []
    for side, sy in (("left", 1.0), ("right", -1.0)):
        yc = sy * t.gauge_m / 2
        ya, yb = sorted((yc - t.width_m / 2, yc + t.width_m / 2))
        out.append(f'<geom name="track_{side}_belt" class="belt" type="box" size="{_vec(half_axle, t.width_m / 2, r)}" '
                   f'pos="0 {_f(yc)} 0" mass="{_f(belt_mass)}" surfacevel="{_f(-v)} 0 0 0 0 0"/>')
        for end, sx in (("front", 1.0), ("rear", -1.0)):
            out.append(f'<geom name="track_{side}_{end}" class="belt" type="cylinder" size="{_f(r)}" '
                       f'fromto="{_f(sx * half_axle)} {_f(ya)} 0 {_f(sx * half_axle)} {_f(yb)} 0" '
                       f'mass="{_f(pulley_mass)}" surfacevel="0 0 0 0 0 {_f(-v / r)}"/>')
    return "\n      ".join(out)


def _passenger_inside(d: RobotDescription) -> str:
    """The passenger body's seat sensor site (at the seat surface under the centre of mass) and, with a
    cushion, the vertical slide joint whose spring and damper are the cushion: k = m (2 pi f)^2,
    c = 2 zeta sqrt(k m) for the description's passenger (the env rescales both with the passenger's mass)."""
    s, p = d.seat, d.passenger
    site = (f'          <site name="seat_sensor" pos="0 0 {_f(-p.com_above_seat_m)}" size="0.02" '
            f'rgba="0 0.6 1 1" group="4"/>\n')
    if s.cushion_hz <= 0:
        return site
    k = p.mass_kg * (2 * math.pi * s.cushion_hz) ** 2
    c = 2 * s.cushion_damping_ratio * math.sqrt(k * p.mass_kg)
    # range: a 0.1 m cushion, far more than the 1.2 cm it sags under gravity at 4.5 Hz
    return (f'          <joint name="cushion" type="slide" axis="0 0 1" stiffness="{_f(k)}" damping="{_f(c)}" '
            f'range="-0.1 0.1" limited="true"/>\n{site}')


def _seat_and_passenger(d: RobotDescription) -> tuple[str, str]:
    """The seat, backrest and passenger (inside the chassis body), and the seat's actuator if any."""
    s, p = d.seat, d.passenger
    seat_top = s.z_m + 0.04
    pz = seat_top + p.com_above_seat_m
    inertia = _box_inertia(p.mass_kg, PASSENGER_HALF_SIZE_M)
    inner = _passenger_inside(d)
    passenger = (f'<body name="passenger" pos="{_vec(p.com_x_m, 0, pz)}">\n'
                 f'          <inertial pos="0 0 0" mass="{_f(p.mass_kg)}" diaginertia="{_vec(*inertia)}"/>\n'
                 f'          <geom name="payload" class="visual" type="box" size="{_vec(*PASSENGER_HALF_SIZE_M)}" '
                 f'rgba="0.75 0.55 0.4 0.9"/>\n{inner}        </body>')
    post_half = max((s.z_m - 0.04 - (d.chassis.z_m + d.chassis.height_m / 2)) / 2, 0.01)
    post = (f'<geom name="seat_post" class="visual" type="cylinder" size="0.04 {_f(post_half)}" '
            f'pos="{_vec(s.x_m, 0, s.z_m - 0.04 - post_half)}" rgba="0.5 0.5 0.55 1"/>')
    seat_geoms = (f'<geom name="seat" class="collision" type="box" size="0.22 0.22 0.04" pos="{_vec(s.x_m, 0, s.z_m)}" '
                  f'mass="{_f(s.mass_kg)}" rgba="0.5 0.5 0.55 1"/>\n'
                  f'        <geom name="backrest" class="collision" type="box" size="0.03 0.22 0.22" '
                  f'pos="{_vec(s.x_m - 0.22, 0, s.z_m + 0.25)}" mass="0.001" rgba="0.5 0.5 0.55 1"/>')
    if s.mechanism == "fixed":
        return f"{post}\n      {seat_geoms}\n      {passenger}", ""
    # A pitching seat: a body hinged under the pan; seat and passenger positions are given relative to it.
    pivot_z = s.z_m - 0.04
    rel = (f'<geom name="seat" class="collision" type="box" size="0.22 0.22 0.04" pos="0 0 0.04" '
           f'mass="{_f(s.mass_kg)}" rgba="0.5 0.5 0.55 1"/>\n'
           f'        <geom name="backrest" class="collision" type="box" size="0.03 0.22 0.22" '
           f'pos="-0.22 0 0.29" mass="0.001" rgba="0.5 0.5 0.55 1"/>\n'
           f'        <body name="passenger" pos="{_vec(p.com_x_m - s.x_m, 0, pz - pivot_z)}">\n'
           f'          <inertial pos="0 0 0" mass="{_f(p.mass_kg)}" diaginertia="{_vec(*inertia)}"/>\n'
           f'          <geom name="payload" class="visual" type="box" size="{_vec(*PASSENGER_HALF_SIZE_M)}" '
           f'rgba="0.75 0.55 0.4 0.9"/>\n{inner}        </body>')
    lim = s.pitch_limit_deg
    # Positive seat pitch = front of the seat down (the sense that levels it while climbing).
    body = (f'{post}\n      <body name="seat_frame" pos="{_vec(s.x_m, 0, pivot_z)}">\n'
            f'        <joint name="seat_pitch" type="hinge" axis="0 1 0" range="{_f(-lim)} {_f(lim)}" '
            f'damping="{_f(s.servo_torque_nm / s.servo_speed_rad_s)}" armature="0.5"/>\n'
            f'        {rel}\n      </body>')
    actuator = (f'<position name="seat_pitch" joint="seat_pitch" kp="{_f(10 * s.servo_torque_nm)}" '
                f'forcerange="{_vec(-s.servo_torque_nm, s.servo_torque_nm)}" '
                f'ctrlrange="{_vec(-math.radians(lim), math.radians(lim))}"/>')
    return body, actuator


def robot_mjcf(d: RobotDescription) -> str:
    """The robot's MJCF (a ``<mujoco>`` document the scene includes)."""
    c, cam, sv = d.chassis, d.cameras, d.servos
    seat, seat_actuator = _seat_and_passenger(d)
    battery = (f'<geom name="battery" class="visual" type="box" size="0.12 0.12 0.05" '
               f'pos="{_vec(c.battery_x_m, 0, c.battery_z_m)}" mass="{_f(c.battery_kg)}" density="0" '
               f'rgba="0.2 0.25 0.2 1"/>' if c.battery_kg > 0 else "")
    tilt = math.radians(cam.tilt_deg)
    s, co = math.sin(tilt), math.cos(tilt)
    lim = math.radians(sv.limit_deg)
    # one hinge, servo and angle sensor per flipper servo of the topology, in action order
    flippers = "\n      ".join(_flipper_body(d, servo) for servo in d.flipper_servos)
    servos = "\n    ".join(f'<position name="{j.name}" class="flipper_servo" joint="{j.name}"/>'
                           for j in d.flipper_servos)
    angles = "\n    ".join(f'<jointpos name="{j.name}_pos" joint="{j.name}"/>' for j in d.flipper_servos)
    return f"""<mujoco model="{d.name.replace("&", "&amp;").replace('"', "&quot;")}">
  <!-- Compiled by flipper_rl.sim.robot_mjcf from the robot description {d.name!r}; edit the description. -->
  <default>
    <default class="robot">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="1" density="0"/>
      </default>
      <default class="collision">
        <!-- Low friction on purpose: MuJoCo takes the larger of two geoms' friction, so the terrain sets it. -->
        <geom contype="2" conaffinity="1" group="3" friction="0.1 0.005 0.0001"
              margin="0.002" condim="3" rgba="0.2 0.2 0.2 1"/>
        <default class="belt">
          <geom rgba="0.12 0.12 0.12 1"/>
        </default>
      </default>
      <default class="flipper_servo">
        <position kp="{_f(sv.kp_nm_per_rad)}" forcerange="{_vec(-sv.torque_nm, sv.torque_nm)}"
                  ctrlrange="{_vec(-lim, lim)}"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" pos="0 0 {_f(d.chassis_height_m)}" childclass="robot">
      <freejoint name="root"/>
      <camera name="chase" mode="trackcom" pos="-1.6 -2.4 1.4"
              xyaxes="0.832 -0.555 0 0.198 0.296 0.934" fovy="50"/>
      <site name="imu" pos="0 0 {_f(cam.imu_z_m)}" size="0.02" rgba="1 0 0 1" group="4"/>
      <geom name="chassis_box" class="collision" type="box" size="{_vec(c.length_m / 2, c.width_m / 2, c.height_m / 2)}"
            pos="0 0 {_f(c.z_m)}" mass="{_f(c.mass_kg)}" rgba="0.35 0.45 0.6 1"/>
      {battery}
      {seat}
      <camera name="front_depth" pos="{_vec(cam.x_m, 0, cam.z_m)}" xyaxes="0 -1 0 {_vec(s, 0, co)}"
              fovy="{_f(cam.fovy_deg)}"/>
      <camera name="back_depth" pos="{_vec(-cam.x_m, 0, cam.z_m)}" xyaxes="0 1 0 {_vec(-s, 0, co)}"
              fovy="{_f(cam.fovy_deg)}"/>
      <geom name="front_kinect" class="visual" type="box" size="0.03 0.09 0.02"
            pos="{_vec(cam.x_m, 0, cam.z_m)}" euler="0 {_f(cam.tilt_deg)} 0" rgba="0.1 0.1 0.1 1"/>
      <geom name="back_kinect" class="visual" type="box" size="0.03 0.09 0.02"
            pos="{_vec(-cam.x_m, 0, cam.z_m)}" euler="0 {_f(-cam.tilt_deg)} 0" rgba="0.1 0.1 0.1 1"/>
      {_tracks(d)}
      {flippers}
    </body>
  </worldbody>

  <actuator>
    {servos}
    {seat_actuator}
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <framequat name="chassis_quat" objtype="body" objname="chassis"/>
    {angles}
    <accelerometer name="seat_accel" site="seat_sensor"/>
    <gyro name="seat_gyro" site="seat_sensor"/>
    <framequat name="seat_quat" objtype="site" objname="seat_sensor"/>
  </sensor>
</mujoco>
"""
