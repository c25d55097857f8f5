"""Bad map files and URDFs given to the robot import: each refused in one line that names the file and
the field (or the URDF's link, joint or element) at fault. Every case is the fixture
(tests/data/fixture_tracker) with one edit."""

from __future__ import annotations

from pathlib import Path

import pytest

from flipper_rl.sim.robot_import import import_robot

DATA = Path(__file__).parent / "data" / "fixture_tracker"


def _case(tmp_path: Path, urdf=None, map_=None, suffix=".urdf") -> tuple[Path, Path]:
    """The fixture's URDF (or xacro) and map in ``tmp_path``, each with (old, new) replacements applied;
    the map's mesh package points back at the fixture's folder."""
    source = DATA / ("fixture_tracker" + (".urdf.xacro" if suffix == ".xacro" else ".urdf"))
    text = source.read_text()
    for old, new in urdf or ():
        assert old in text, old
        text = text.replace(old, new)
    urdf_path = tmp_path / ("robot" + (".urdf.xacro" if suffix == ".xacro" else ".urdf"))
    urdf_path.write_text(text)
    text = (DATA / "fixture_tracker.map.toml").read_text().replace('fixture_tracker = "."',
                                                                   f'fixture_tracker = "{DATA}"')
    for old, new in map_ or ():
        assert old in text, old
        text = text.replace(old, new)
    map_path = tmp_path / "robot.map.toml"
    map_path.write_text(text)
    return urdf_path, map_path


def _refused(urdf_path: Path, map_path: Path, *fragments: str) -> str:
    with pytest.raises(ValueError) as info:
        import_robot(urdf_path, map_path)
    message = str(info.value)
    assert "\n" not in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_the_unedited_case_imports(tmp_path):
    assert import_robot(*_case(tmp_path)).description.name == "fixture-tracker"


# --- map files ------------------------------------------------------------------------------
@pytest.mark.parametrize(("edit", "fragments"), [
    (("[chassis]", "[chassis"), ("not valid TOML",)),
    (("[seat]", "[sofa]\n[seat]"), ("unknown key(s) 'sofa'", "allowed:")),
    (('[servos]\n', '[servo]\n'), ("unknown key(s) 'servo'",)),
    (('name = "fixture-tracker"\n', ''), ("name=None",)),
    (('[passenger]\n', '[cargo]\n'), ("unknown key(s) 'cargo'",)),
    (('tip_radius_m = 0.05\n', ''), ("[flippers] is missing tip_radius_m",)),
    (('fovy_deg = 58.0', 'fovy_deg = "wide"'), ("[cameras] fovy_deg='wide'", "not a number")),
    (('links = ["left_track", "right_track"]', 'links = ["left_track"]'), ("[tracks] links=['left_track']",
                                                                           "two link names")),
    (('link = "base_link"', 'link = "body"'), ("[chassis] link='body'", "not a link of URDF", "allowed:")),
    (('rear = ["rear_left_flipper_joint"', 'rear = ["imu_link_joint"'), ("[flippers] rear='imu_link_joint'",
                                                                        "fixed joint")),
    (('link = "seat_link"\n', 'link = "seat_link"\nz_m = 0.5\n'), ("[seat] gives z_m beside link='seat_link'",)),
    (('fixture_tracker = "', 'other = "'), ("package 'fixture_tracker'", "[packages] of map file")),
    (('[packages]\n', '[packages]\nbroken = 3\n'), ("[packages] broken=3", "a folder")),
    (('front_link = "front_camera_link"\n', ''), ("[cameras] has no front_link and no x_m, z_m, tilt_deg",)),
    (('imu_link = "imu_link"\n', 'imu_link = "imu_link"\nimu_z_m = 0.1\n'),
     ("[cameras] gives imu_z_m beside imu_link='imu_link'",)),
    (('fovy_deg = 58.0', 'fovy_deg = 200.0'), ("[cameras] fovy_deg=200.0", "robot.urdf")),
    (('mass_kg = 60.0', 'mass_kg = 30.0'), ("[passenger] mass_kg=30.0", "range_kg")),
    (('tip_radius_m = 0.05', 'tip_radius_m = 0.05\nflat_angle_rad = "flat"'),
     ("[flippers] flat_angle_rad='flat'", "not an angle", "[FRONT, REAR]")),
    (('tip_radius_m = 0.05', 'tip_radius_m = 0.05\nflat_angle_rad = [0.1, 0.2, 0.3]'),
     ("[flippers] flat_angle_rad=[0.1, 0.2, 0.3]", "not an angle")),
    (('fovy_deg = 58.0', 'fovy_deg = nan'), ("[cameras] fovy_deg=nan", "a finite number")),
    (('links = ["left_track", "right_track"]\n', ''), ("[tracks] has no links and no mass_kg", "allowed: links")),
    (('links = ["left_track", "right_track"]', 'links = ["left_track", "right_track"]\nmass_kg = 2.0'),
     ("[tracks] gives mass_kg beside links=",)),
    (('[packages]', '[xacro]\nenv = { FLAG = 1 }\n\n[packages]'), ("[xacro] env=", "not a table of text")),
])
def test_bad_map_file(tmp_path, edit, fragments):
    urdf_path, map_path = _case(tmp_path, map_=[edit])
    message = _refused(urdf_path, map_path, *fragments)
    assert "robot.map.toml" in message


def test_a_flat_angle_outside_a_joints_range(tmp_path):
    """The tracker's joints allow -1.2..1.2 rad: lying flat at 1.5 leaves no range above it."""
    urdf_path, map_path = _case(tmp_path, map_=[('tip_radius_m = 0.05', 'tip_radius_m = 0.05\nflat_angle_rad = 1.5')])
    _refused(urdf_path, map_path, "robot.urdf", "joint 'front_left_flipper_joint'", "about its flat angle 1.5 rad",
             "[flippers] flat_angle_rad")


def test_missing_map_file(tmp_path):
    urdf_path, _ = _case(tmp_path)
    _refused(urdf_path, tmp_path / "absent.toml", "map file", "absent.toml", "cannot be read")


# --- URDFs ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("edit", "fragments"), [
    (('<robot name="fixture_tracker">', '<robot name="fixture_tracker"><link>'), ("not well-formed XML",)),
    (('<mass value="3.5"/>', '<mass value="heavy"/>'), ("cannot be parsed", "heavy")),
    (('<limit effort="60.0" lower="-1.2" upper="1.2" velocity="1.5"/>', '<limit lower="-1.2" upper="1.2"/>'),
     ("joint 'front_left_flipper_joint'", "effort")),
    (('<axis xyz="0 -1 0"/>', '<axis xyz="0 0 1"/>'), ("joint 'front_left_flipper_joint'", "sideways axis")),
    (('<origin xyz="0.32 0.335 0.1"/>', '<origin xyz="0.25 0.335 0.1"/>'), ("[flippers] front joints",
                                                                           "one axle")),
    (('lower="-1.2"', 'lower="0.1"'), ("joint 'front_left_flipper_joint'", "a range about the flat angle",
                                       "flat_angle_rad")),
    # a no-load speed of 1e9 rad/s: joint damping 1.2e-7 N m s/rad, which the load-time settle refuses
    (('velocity="1.5"', 'velocity="1000000000.0"'), ("cannot be simulated", "damping_nms_per_rad=1.2e-07")),
    (('<mass value="3.5"/>', '<mass value="0.0"/>'), ("link 'right_track'", "no mass")),
    (('<parent link="base_link"/>\n    <child link="imu_link"/>', '<parent link="imu_link"/>\n    '
      '<child link="imu_link"/>'), ("loop", "imu_link")),
    (('<parent link="base_link"/>\n    <child link="seat_link"/>', '<parent link="ghost"/>\n    '
      '<child link="seat_link"/>'), ("joint 'seat_link_joint'", "'ghost'")),
    (('package://fixture_tracker/meshes/track.obj', 'package://fixture_tracker/meshes/none.obj'),
     ("link 'left_track'", "none.obj", "cannot be read")),
])
def test_bad_urdf(tmp_path, edit, fragments):
    urdf_path, map_path = _case(tmp_path, urdf=[edit])
    message = _refused(urdf_path, map_path, *fragments)
    assert "robot.urdf" in message


def test_missing_urdf(tmp_path):
    _, map_path = _case(tmp_path)
    _refused(tmp_path / "absent.urdf", map_path, "URDF", "absent.urdf", "no such file")


def test_bad_xacro(tmp_path):
    urdf_path, map_path = _case(tmp_path, urdf=[('value="${mass}"', 'value="${weight}"')], suffix=".xacro")
    _refused(urdf_path, map_path, "robot.urdf.xacro", "xacro cannot expand it", "weight")


def test_xacro_find_of_a_package_the_map_lacks(tmp_path):
    urdf_path, map_path = _case(tmp_path)
    wrapper = tmp_path / "robot.xacro"
    wrapper.write_text('<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
                       '  <xacro:include filename="$(find velodyne_description)/urdf/VLP-16.urdf.xacro"/>\n</robot>\n')
    _refused(wrapper, map_path, "robot.xacro", "$(find velodyne_description)", "[packages] of map file")


def test_no_geometry_and_no_size(tmp_path):
    """A chassis link with no geometry: the map must state its size."""
    drop = ('<collision>\n      <origin xyz="0.02 0 0.18"/>\n      <geometry>\n        <box size="0.7 0.36 0.14"/>'
            '\n      </geometry>\n    </collision>\n', '')
    urdf_path, map_path = _case(tmp_path, urdf=[drop])
    _refused(urdf_path, map_path, "link 'base_link'", "chassis.length_m", "[chassis] length_m in the map file")
    sizes = ('link = "base_link"\n', 'link = "base_link"\nlength_m = 0.7\nwidth_m = 0.36\nheight_m = 0.14\n'
             'z_m = 0.08\n')
    urdf_path, map_path = _case(tmp_path, urdf=[drop], map_=[sizes])
    assert import_robot(urdf_path, map_path).description.chassis.length_m == 0.7
