"""``flipper-rl robots import``: the fixture robot (tests/data/fixture_tracker, written for these tests)
from its URDF and its xacro source, compiled by the project's MJCF builder, its masses and joint limits
against the URDF's as yourdfpy reads them, and the file written back."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yourdfpy
from typer.testing import CliRunner

from flipper_rl.cli.app import app
from flipper_rl.sim.robot_description import load_robot
from flipper_rl.sim.robot_import import import_robot, imported_toml
from flipper_rl.sim.robot_mjcf import robot_mjcf

DATA = Path(__file__).parent / "data" / "fixture_tracker"
URDF = DATA / "fixture_tracker.urdf"
XACRO = DATA / "fixture_tracker.urdf.xacro"
MAP = DATA / "fixture_tracker.map.toml"
FLIPPER_JOINTS = ("front_left_flipper_joint", "front_right_flipper_joint", "rear_left_flipper_joint",
                  "rear_right_flipper_joint")


@pytest.fixture(scope="module")
def imported():
    return import_robot(URDF, MAP)


@pytest.fixture(scope="module")
def urdf():
    return yourdfpy.URDF.load(str(URDF), build_scene_graph=False, load_meshes=False)


def _mass(urdf, *links: str) -> float:
    return math.fsum(urdf.link_map[name].inertial.mass for name in links)


def test_masses_are_the_urdfs(imported, urdf):
    d = imported.description
    # base_link carries the camera and IMU links fixed to it; the left track its sprocket
    assert d.chassis.mass_kg == pytest.approx(_mass(urdf, "base_link", "front_camera_link", "rear_camera_link",
                                                    "imu_link"), abs=1e-9)
    assert 2 * d.tracks.mass_kg == pytest.approx(_mass(urdf, "left_track", "left_sprocket", "right_track"), abs=1e-9)
    assert d.flippers.pair_mass_kg == pytest.approx(_mass(urdf, "front_left_flipper", "front_right_flipper"), abs=1e-9)
    assert d.seat.mass_kg == pytest.approx(_mass(urdf, "seat_link"), abs=1e-9)
    every_link = _mass(urdf, *urdf.link_map)
    assert d.total_mass_kg - d.passenger.mass_kg == pytest.approx(every_link, abs=1e-9)


def test_joint_limits_effort_and_velocity_are_the_urdfs(imported, urdf):
    sv = imported.description.servos
    limits = [urdf.joint_map[j].limit for j in FLIPPER_JOINTS]
    assert math.radians(sv.limit_deg) == pytest.approx(min(min(-lim.lower, lim.upper) for lim in limits), abs=1e-9)
    assert sv.torque_nm == pytest.approx(limits[0].effort + limits[1].effort, abs=1e-9)  # a pair moves as one
    assert sv.torque_nm / sv.damping_nms_per_rad == pytest.approx(min(lim.velocity for lim in limits), abs=1e-9)


def test_geometry_in_the_description_frame(imported):
    """The fixture's base_link origin is 0.02 m behind and 0.1 m below the axles' midpoint: every pose
    moves by that; sizes come from the bounding boxes of the mesh (tracks) and the primitives."""
    d = imported.description
    expected = {("tracks", "axle_spacing_m"): 0.6, ("tracks", "pulley_radius_m"): 0.1, ("tracks", "width_m"): 0.1,
                ("tracks", "gauge_m"): 0.5, ("flippers", "length_m"): 0.3, ("flippers", "width_m"): 0.05,
                ("chassis", "length_m"): 0.7, ("chassis", "width_m"): 0.36, ("chassis", "height_m"): 0.14,
                ("chassis", "z_m"): 0.08, ("cameras", "x_m"): 0.4, ("cameras", "z_m"): 0.45,
                ("cameras", "tilt_deg"): 20.0, ("cameras", "imu_z_m"): 0.1, ("seat", "x_m"): -0.02,
                ("seat", "z_m"): 0.45}
    got = {key: getattr(getattr(d, key[0]), key[1]) for key in expected}
    assert got == pytest.approx(expected, abs=1e-9)


def test_joint_dynamics_damping_is_noted_not_used(tmp_path, imported):
    limit = '<limit effort="60.0" lower="-1.2" upper="1.2" velocity="1.5"/>'
    path = tmp_path / "robot.urdf"
    path.write_text(URDF.read_text().replace(limit, limit + '<dynamics damping="150"/>'))
    text = MAP.read_text().replace('fixture_tracker = "."', f'fixture_tracker = "{DATA}"')
    (tmp_path / "map.toml").write_text(text)
    robot = import_robot(path, tmp_path / "map.toml")
    assert robot.description == imported.description
    assert any("<dynamics damping=150> is not used" in note for note in robot.notes)


def test_compiles_through_the_mjcf_builder(imported, urdf):
    d = imported.description
    model = mujoco.MjModel.from_xml_string(robot_mjcf(d))
    for name in ("front_flipper", "rear_flipper"):
        # robot_mjcf writes 6 significant digits (degrees): 1.2 rad is 68.7549 deg there
        assert model.jnt_range[model.joint(name).id] == pytest.approx([-1.2, 1.2], abs=1e-6)
        assert model.actuator(name).forcerange == pytest.approx([-d.servos.torque_nm, d.servos.torque_nm])
    compiled = float(np.sum(model.body_mass))
    assert compiled == pytest.approx(_mass(urdf, *urdf.link_map) + d.passenger.mass_kg + 0.001, rel=1e-5)


def test_written_file_loads_back_with_its_assumptions(imported, tmp_path):
    out = tmp_path / "fixture.toml"
    out.write_text(imported_toml(imported))
    text = out.read_text()
    assert load_robot(out) == imported.description
    assert "servos.torque_nm: 120 N m per pair" in text
    assert "the URDF's pivots are at +-0.335" in text  # where the description puts the flippers elsewhere
    assert all(line.startswith("#") for line in text.splitlines()[: len(imported.notes) + 3])


def test_xacro_expands_to_the_same_robot(imported):
    assert import_robot(XACRO, MAP).description == imported.description


def test_xacro_args_from_the_map(tmp_path):
    text = MAP.read_text().replace('[packages]', '[xacro]\nargs = { flipper_effort = "80.0" }\n\n[packages]')
    text = text.replace('fixture_tracker = "."', f'fixture_tracker = "{DATA}"')
    path = tmp_path / "map.toml"
    path.write_text(text)
    assert import_robot(XACRO, path).description.servos.torque_nm == pytest.approx(160.0, abs=1e-9)


def test_xacro_finds_packages_through_the_map(tmp_path, imported):
    """``$(find NAME)`` resolves to the map's [packages] folder (no ROS install needed)."""
    wrapper = tmp_path / "wrapper.urdf.xacro"
    wrapper.write_text('<robot name="fixture_tracker" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
                       '  <xacro:include filename="$(find fixture_tracker)/fixture_tracker.urdf.xacro"/>\n</robot>\n')
    path = tmp_path / "map.toml"
    path.write_text(MAP.read_text().replace('fixture_tracker = "."', f'fixture_tracker = "{DATA}"'))
    assert import_robot(wrapper, path).description == imported.description


def test_cameras_and_imu_from_the_map_where_it_names_no_link(tmp_path, imported):
    text = MAP.read_text().replace('fixture_tracker = "."', f'fixture_tracker = "{DATA}"')
    text = text.replace('front_link = "front_camera_link"\n', 'x_m = 0.4\nz_m = 0.45\ntilt_deg = 20.0\n')
    text = text.replace('imu_link = "imu_link"\n', 'imu_z_m = 0.1\n')
    path = tmp_path / "map.toml"
    path.write_text(text)
    d = import_robot(URDF, path).description
    assert d.cameras == imported.description.cameras
    # the IMU link's 0.05 kg and the camera's 0.2 kg are still the chassis's: only where they are is stated
    assert d.chassis.mass_kg == imported.description.chassis.mass_kg


def test_cli_import_writes_a_robot_file(tmp_path):
    runner, out = CliRunner(), tmp_path / "fixture.toml"
    args = ["robots", "import", str(URDF), "--map", str(MAP), "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "fixture-tracker" in result.output and out.is_file()
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "--force" in again.output
    shown = runner.invoke(app, ["robots", "--show", str(out)])
    assert shown.exit_code == 0 and 'name = "fixture-tracker"' in shown.output
    bad = runner.invoke(app, ["robots", "import", str(URDF), "--map", str(DATA / "none.toml"), "--out",
                              str(tmp_path / "x.toml")])
    assert bad.exit_code == 2 and "none.toml" in bad.output and not (tmp_path / "x.toml").exists()
