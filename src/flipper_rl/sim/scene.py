"""Scene assembly: the robot's MJCF included into a world with a flight of stairs.

The robot's MJCF is compiled from its description (:mod:`flipper_rl.sim.robot_mjcf`) and stays a
document of its own; the scene is generated per flight and includes it through MuJoCo's virtual file
system, so a new geometry costs one compile (about 2 ms) at reset.
"""

from __future__ import annotations

import mujoco

from flipper_rl.sim.robot import robot_xml
from flipper_rl.sim.robot_description import RobotDescription
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.stairs import StairSpec

SCENE_TEMPLATE = """
<mujoco model="flipper_stairs">
  <compiler angle="degree"/>
  <!-- Solver settings from shared/reference/simulation-findings.md: implicitfast + elliptic
       cones with impratio 1 keep the belts from creeping back on stair edges. -->
  <option timestep="{timestep}" integrator="implicitfast" cone="elliptic" impratio="1"
          iterations="50" ls_iterations="20"/>
  <size memory="8M"/>
  <!-- No shadows and no reflections: videos render in software (llvmpipe) here, and each
       costs an extra pass (135 -> 70 ms per 640x480 frame without shadows). -->
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25"
             width="64" height="64"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.45 0.45 0.42" rgb2="0.38 0.38 0.36"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="stair_a" rgba="0.72 0.66 0.58 1"/>
    <material name="stair_b" rgba="0.64 0.58 0.5 1"/>
  </asset>
  <default>
    <default class="terrain">
      <geom contype="1" conaffinity="2" group="0" condim="3"/>
    </default>
  </default>
  <include file="robot.xml"/>
  <worldbody>
    <light name="sun" pos="0 0 5" dir="-0.3 0.3 -1" directional="true" castshadow="false"/>
    {stairs}
  </worldbody>
</mujoco>
"""


def scene_xml(spec: StairSpec | CourseSpec, timestep_s: float) -> str:
    """Full scene MJCF for ``spec`` (the robot comes in through ``<include>``).

    A terrain with assets of its own (a heightfield: :meth:`~flipper_rl.sim.terrain.rough.RoughCourse.mjcf_assets`)
    has them added to the scene's ``<asset>``; every other terrain's scene is the template's text as it was.
    """
    xml = SCENE_TEMPLATE.format(timestep=timestep_s, stairs=spec.mjcf())
    assets = getattr(spec, "mjcf_assets", None)
    if assets is not None:
        xml = xml.replace("\n  </asset>", f"\n    {assets()}\n  </asset>", 1)
    return xml


def build_model(spec: StairSpec | CourseSpec, timestep_s: float = 0.002,
                robot: str | RobotDescription | None = None) -> mujoco.MjModel:
    """Compile ``robot`` (default ``b-free``) on the terrain ``spec``."""
    assets = {"robot.xml": robot_xml(robot).encode()}
    return mujoco.MjModel.from_xml_string(scene_xml(spec, timestep_s), assets)
