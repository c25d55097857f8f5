"""The robot import's map features for flippers that do not lie flat at joint angle 0 and for robots
whose tracks are their flippers: ``[flippers] flat_angle_rad`` on the fixture tracker
(tests/data/fixture_tracker), and tests/data/fixture_flipper_tracks (a robot written for these tests:
four tracked flippers on a body, no main track links, joint angle 0 pointing them up, -pi/2 flat);
also ``[xacro] env`` and a map whose [packages] are relative to the working directory."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import pytest
import yourdfpy

from flipper_rl.sim.robot_import import import_robot
from flipper_rl.sim.robot_mjcf import robot_mjcf

DATA = Path(__file__).parent / "data"
TRACKER = DATA / "fixture_tracker"
FLIPPERS = DATA / "fixture_flipper_tracks"
URDF = FLIPPERS / "fixture_flipper_tracks.urdf"
MAP = FLIPPERS / "fixture_flipper_tracks.map.toml"


def _tracker_map(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    """The fixture tracker's map with its package pointing back at its folder, ``edits`` applied."""
    text = (TRACKER / "fixture_tracker.map.toml").read_text().replace('fixture_tracker = "."',
                                                                     f'fixture_tracker = "{TRACKER}"')
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "map.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def flipper_tracks():
    return import_robot(URDF, MAP)


# --- [flippers] flat_angle_rad ------------------------------------------------------------------
def test_the_range_is_taken_about_the_flat_angle(tmp_path):
    """The tracker's joints allow -1.2..1.2 rad: lying flat at 0.2 (front) and -0.3 (rear) leaves
    -1.4..1.0 and -0.9..1.5 about flat, so the pairs' common +- range is 0.9 rad."""
    path = _tracker_map(tmp_path, ("tip_radius_m = 0.05", "tip_radius_m = 0.05\nflat_angle_rad = [0.2, -0.3]"))
    robot = import_robot(TRACKER / "fixture_tracker.urdf", path)
    assert math.radians(robot.description.servos.limit_deg) == pytest.approx(0.9, abs=1e-9)
    assert any("-0.3 rad (rear) is the flippers lying flat" in note for note in robot.notes)


def test_the_flippers_are_measured_at_the_flat_angle(tmp_path):
    """One angle for both pairs: each flipper is measured turned by it. The tracker's tip pulley (its
    box 0.05 m either side of a centre 0.3 m out) turned by 0.2 rad reaches (0.3 + 0.05) cos 0.2 +
    0.05 sin 0.2 past the pivot; less the tip radius, that is the length."""
    path = _tracker_map(tmp_path, ("tip_radius_m = 0.05", "tip_radius_m = 0.05\nflat_angle_rad = 0.2"))
    d = import_robot(TRACKER / "fixture_tracker.urdf", path).description
    assert d.flippers.length_m == pytest.approx(0.35 * math.cos(0.2) + 0.05 * math.sin(0.2) - 0.05, abs=1e-9)
    assert math.radians(d.servos.limit_deg) == pytest.approx(1.0, abs=1e-9)


# --- a robot whose tracks are its flippers -------------------------------------------------------
def test_flipper_tracks_geometry_in_the_description_frame(flipper_tracks):
    """Its flippers point up at joint angle 0; lying flat at -pi/2, front ones forward and rear ones
    backward, they give the main tracks' pulley radius (the pivot pulley, 0.1 m), width and gauge."""
    d = flipper_tracks.description
    expected = {("tracks", "axle_spacing_m"): 0.5, ("tracks", "pulley_radius_m"): 0.1, ("tracks", "width_m"): 0.06,
                ("tracks", "gauge_m"): 0.4, ("tracks", "mass_kg"): 0.5, ("flippers", "length_m"): 0.3,
                ("flippers", "width_m"): 0.06, ("flippers", "tip_radius_m"): 0.04, ("servos", "limit_deg"): 90.0,
                ("servos", "torque_nm"): 100.0, ("servos", "damping_nms_per_rad"): 50.0,
                ("chassis", "z_m"): 0.04, ("cameras", "x_m"): 0.3, ("cameras", "z_m"): 0.15}
    got = {key: getattr(getattr(d, key[0]), key[1]) for key in expected}
    assert got == pytest.approx(expected, abs=1e-9)
    assert any(note.startswith("tracks: APPROXIMATED") and "no belt there" in note for note in flipper_tracks.notes)


def test_flipper_tracks_keep_the_urdfs_total_mass(flipper_tracks):
    """The approximated main tracks' mass (the map's) comes out of the chassis's: the total is the URDF's."""
    urdf = yourdfpy.URDF.load(str(URDF), build_scene_graph=False, load_meshes=False)
    masses = {name: (link.inertial.mass if link.inertial else 0.0) for name, link in urdf.link_map.items()}
    d = flipper_tracks.description
    assert d.total_mass_kg - d.passenger.mass_kg - d.seat.mass_kg == pytest.approx(math.fsum(masses.values()),
                                                                                 abs=1e-9)
    chassis_part = masses["body"] + masses["front_camera_link"] + masses["rear_camera_link"] + masses["imu_link"]
    assert d.chassis.mass_kg == pytest.approx(chassis_part - 2 * 0.5, abs=1e-9)
    assert d.flippers.pair_mass_kg == pytest.approx(masses["front_left_flipper"] + masses["front_right_flipper"])


def test_flipper_tracks_compile_with_the_joint_range_about_flat(flipper_tracks):
    model = mujoco.MjModel.from_xml_string(robot_mjcf(flipper_tracks.description))
    for name in ("front_flipper", "rear_flipper"):
        assert model.jnt_range[model.joint(name).id] == pytest.approx([-math.pi / 2, math.pi / 2], abs=1e-6)


def test_flipper_tracks_sizes_the_map_states_win(tmp_path, flipper_tracks):
    text = MAP.read_text().replace("mass_kg = 0.5\n", "mass_kg = 0.5\nwidth_m = 0.05\npulley_radius_m = 0.11\n", 1)
    path = tmp_path / "map.toml"
    path.write_text(text)
    robot = import_robot(URDF, path)
    assert (robot.description.tracks.width_m, robot.description.tracks.pulley_radius_m) == (0.05, 0.11)
    assert robot.description.tracks.gauge_m == flipper_tracks.description.tracks.gauge_m
    assert any("tracks.width_m: 0.05 from the map file (measured" in note for note in robot.notes)


def test_flipper_tracks_mass_must_leave_the_chassis_some(tmp_path):
    path = tmp_path / "map.toml"
    path.write_text(MAP.read_text().replace("mass_kg = 0.5\n", "mass_kg = 10.5\n", 1))
    with pytest.raises(ValueError, match=r"map\.toml.*\[tracks\] mass_kg=10\.5 twice is not below the chassis part's "
                                         r"20\.3 kg"):
        import_robot(URDF, path)


# --- xacro's environment and relative packages -------------------------------------------------
def _env_wrapper(tmp_path: Path, call: str) -> Path:
    """A xacro file that includes the tracker's through an environment variable (``call``)."""
    wrapper = tmp_path / "wrapper.urdf.xacro"
    wrapper.write_text('<robot name="fixture_tracker" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
                       f'  <xacro:include filename="$(find fixture_tracker)/{call}"/>\n</robot>\n')
    return wrapper


def test_xacro_env_comes_from_the_map_not_the_shell(tmp_path, monkeypatch):
    expected = import_robot(TRACKER / "fixture_tracker.urdf", _tracker_map(tmp_path)).description
    wrapper = _env_wrapper(tmp_path, "$(env FIXTURE_FILE)")
    given = _tracker_map(tmp_path, ("[packages]", '[xacro]\nenv = { FIXTURE_FILE = "fixture_tracker.urdf.xacro" }\n'
                                                  "\n[packages]"))
    monkeypatch.setenv("FIXTURE_FILE", "none.xacro")  # the shell's value is not read
    assert import_robot(wrapper, given).description == expected
    with pytest.raises(ValueError, match=r"\$\(env FIXTURE_FILE\): \[xacro\] env of map file .* has no 'FIXTURE_FILE'"):
        import_robot(wrapper, _tracker_map(tmp_path))
    monkeypatch.setenv("FIXTURE_FILE", "none.xacro")
    optional = _env_wrapper(tmp_path, "$(optenv FIXTURE_FILE fixture_tracker.urdf.xacro)")
    assert import_robot(optional, _tracker_map(tmp_path)).description == expected  # the default, not the shell's


def test_relative_packages_from_another_working_directory(tmp_path, monkeypatch):
    """A map given by a relative path, its [packages] relative to it: xacro reads an include relative to
    the including file, so ``$(find NAME)`` must be an absolute folder."""
    wrapper = _env_wrapper(tmp_path, "fixture_tracker.urdf.xacro")
    monkeypatch.chdir(DATA)
    robot = import_robot(wrapper, Path("fixture_tracker") / "fixture_tracker.map.toml")
    assert robot.description.name == "fixture-tracker"
