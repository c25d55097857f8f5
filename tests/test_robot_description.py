"""Robot descriptions: the presets compile to the robots they claim, files are read strictly, and the
fingerprint tells machines apart but not passengers."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
import typing
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flipper_rl.sim.robot import RobotHandles
from flipper_rl.sim.robot_description import (
    SECTIONS,
    RobotDescription,
    from_dict,
    load_robot,
    robot_presets,
)
from flipper_rl.sim.robot_mjcf import robot_mjcf
from flipper_rl.sim.robot_text import to_toml
from flipper_rl.sim.scene import scene_xml
from flipper_rl.sim.terrain.stairs import StairSpec
from flipper_rl.validation import field_bounds

V0_XML = Path(__file__).parent / "data" / "robot_b_free_v0.xml"
PROPERTY = settings(max_examples=30, deadline=None)
BACKREST_KG = 0.001
"""The backrest's token mass: in the compiled model, not in RobotDescription.total_mass_kg."""


def _compile(robot_text: str, spec: StairSpec | None = None) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = StairSpec() if spec is None else spec
    model = mujoco.MjModel.from_xml_string(scene_xml(spec, 0.0025), {"robot.xml": robot_text.encode()})
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _replace(d: RobotDescription, section: str, **changes) -> RobotDescription:
    return dataclasses.replace(d, **{section: dataclasses.replace(getattr(d, section), **changes)})


# --- the b-free preset is the hand-written robot of version 0 ----------------------------------
def _robot_bodies(model: mujoco.MjModel) -> np.ndarray:
    chassis = model.body("chassis").id
    return np.flatnonzero(model.body_rootid == chassis)


def _chassis_frame(model, data):
    c = model.body("chassis").id
    return data.xpos[c].copy(), data.xmat[c].reshape(3, 3).copy()


def _composite_inertia(model, data) -> np.ndarray:
    """Inertia of the whole robot about its centre of mass, in the chassis frame."""
    c = model.body("chassis").id
    com = data.subtree_com[c]
    total = np.zeros((3, 3))
    for b in _robot_bodies(model):
        rot = data.ximat[b].reshape(3, 3)
        r = data.xipos[b] - com
        m = model.body_mass[b]
        total += rot @ np.diag(model.body_inertia[b]) @ rot.T + m * (r @ r * np.eye(3) - np.outer(r, r))
    _, frame = _chassis_frame(model, data)
    return frame.T @ total @ frame


def _collision_geoms(model) -> dict[str, int]:
    return {model.geom(i).name: i for i in range(model.ngeom)
            if model.geom_contype[i] == 2 and model.body_rootid[model.geom_bodyid[i]] == model.body("chassis").id}


def _differences(a: tuple, b: tuple) -> list[str]:
    """What differs between two compiled robots (each (model, data)), by name; [] when they agree to
    within the old file's 4-digit roundings (about 5e-6 m, 3e-4 on a unit vector)."""
    (ma, da), (mb, db) = a, b
    out: list[str] = []
    ga, gb = _collision_geoms(ma), _collision_geoms(mb)
    if set(ga) != set(gb):
        out.append(f"geom names {sorted(set(ga) ^ set(gb))}")
    oa, ra = _chassis_frame(ma, da)
    ob, rb = _chassis_frame(mb, db)
    for name in sorted(set(ga) & set(gb)):
        i, j = ga[name], gb[name]
        checks = {
            "type": (ma.geom_type[i], mb.geom_type[j], 0),
            "size": (ma.geom_size[i], mb.geom_size[j], 1e-4),
            "pos": (ra.T @ (da.geom_xpos[i] - oa), rb.T @ (db.geom_xpos[j] - ob), 1e-4),
            "orientation": (ra.T @ da.geom_xmat[i].reshape(3, 3), rb.T @ db.geom_xmat[j].reshape(3, 3), 1e-4),
            "friction": (ma.geom_friction[i], mb.geom_friction[j], 1e-12),
            "margin": (ma.geom_margin[i], mb.geom_margin[j], 1e-12),
            "surfacevel": (ma.geom_surfacevel[i], mb.geom_surfacevel[j], 1e-6),
        }
        out += [f"{what} {name}" for what, (x, y, tol) in checks.items() if not np.allclose(x, y, rtol=0, atol=tol)]
    for cam in ("front_depth", "back_depth"):
        ia, ib = ma.camera(cam).id, mb.camera(cam).id
        if not np.allclose(ra.T @ (da.cam_xpos[ia] - oa), rb.T @ (db.cam_xpos[ib] - ob), atol=1e-4):
            out.append(f"camera pos {cam}")
        # 0.342 / 0.940 in the old file against sin / cos 20 deg: 3e-4 apart after normalising.
        if not np.allclose(ra.T @ da.cam_xmat[ia].reshape(3, 3), rb.T @ db.cam_xmat[ib].reshape(3, 3), atol=1e-3):
            out.append(f"camera axes {cam}")
        if ma.cam_fovy[ia] != mb.cam_fovy[ib]:
            out.append(f"camera fovy {cam}")
    for joint in ("front_flipper", "rear_flipper"):
        ja, jb = ma.joint(joint), mb.joint(joint)
        for what in ("range", "damping", "armature"):
            if not np.allclose(getattr(ja, what), getattr(jb, what), atol=1e-4):
                out.append(f"joint {what} {joint}")
    for act in ("front_flipper", "rear_flipper"):
        xa, xb = ma.actuator(act), mb.actuator(act)
        for what in ("gainprm", "biasprm", "forcerange", "ctrlrange"):
            if not np.allclose(getattr(xa, what), getattr(xb, what), atol=1e-4):
                out.append(f"actuator {what} {act}")
    ca, cb = ma.body("chassis").id, mb.body("chassis").id
    if abs(ma.body_subtreemass[ca] - mb.body_subtreemass[cb]) > 1e-6:
        out.append("total mass")
    if not np.allclose(ra.T @ (da.subtree_com[ca] - oa), rb.T @ (db.subtree_com[cb] - ob), rtol=0, atol=1e-5):
        out.append("centre of mass")
    if not np.allclose(_composite_inertia(ma, da), _composite_inertia(mb, db), rtol=0, atol=1e-4):
        out.append("inertia")
    return out


def test_b_free_preset_is_the_hand_written_v0_robot_and_the_comparison_sees_1_cm_or_1_kg():
    v0 = _compile(V0_XML.read_text())
    preset = load_robot("b-free")
    assert _differences(v0, _compile(robot_mjcf(preset))) == []
    # The old file: 84 kg (plus the 1 g backrest), centre of mass 0.25 m above the axle line.
    (model, data) = v0
    c = model.body("chassis").id
    assert model.body_subtreemass[c] == pytest.approx(84.0 + BACKREST_KG, abs=1e-9)
    assert data.subtree_com[c][2] - data.xpos[c][2] == pytest.approx(0.26, abs=0.015)
    # The same comparison flags a 1 cm or 1 kg change, and names what changed.
    mutations = [
        (("chassis", {"length_m": 0.81}), "size chassis_box"),
        (("tracks", {"gauge_m": 0.55}), "pos track_left_belt"),
        (("seat", {"z_m": 0.46}), "pos seat"),
        (("flippers", {"length_m": 0.36}), "pos front_left_tip"),
        (("cameras", {"z_m": 0.51}), "camera pos front_depth"),
        (("cameras", {"tilt_deg": 21.0}), "camera axes front_depth"),
        (("chassis", {"mass_kg": 41.0}), "total mass"),
        (("passenger", {"mass_kg": 23.0, "range_kg": (22.0, 23.0)}), "total mass"),
        (("tracks", {"mass_kg": 4.5}), "total mass"),  # 1 kg over the two tracks
        (("passenger", {"com_above_seat_m": 0.17}), "centre of mass"),
        (("passenger", {"com_x_m": -0.04}), "centre of mass"),
        (("chassis", {"z_m": 0.11}), "pos chassis_box"),
    ]
    for (section, change), expected in mutations:
        found = _differences(v0, _compile(robot_mjcf(_replace(preset, section, **change))))
        assert expected in found, (section, change, found)
    # Moving 1 kg inside the robot keeps the mass and the centre of mass's x but not the inertia.
    moved = _replace(_replace(preset, "chassis", mass_kg=39.0), "seat", mass_kg=9.0)
    found = _differences(v0, _compile(robot_mjcf(moved)))
    assert "total mass" not in found and "inertia" in found, found


# --- every preset ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(robot_presets()))
def test_every_preset_compiles_rests_at_its_height_and_has_its_documented_dimensions(name):
    desc = load_robot(name)
    assert desc.name == name
    model, data = _compile(robot_mjcf(desc))
    robot = RobotHandles(model, data)
    spec = StairSpec()
    robot.place(0.0, 0.0, 0.0, z_m=spec.start_height_m, chassis_height_m=desc.chassis_height_m)
    robot.set_belt_speed(0.0)
    if robot.seat_actuator is not None:
        robot.set_seat_target(0.0)
    mujoco.mj_step(model, data, nstep=400)  # 1 s
    assert all(w.number == 0 for w in data.warning)
    assert data.ncon > 0
    # At rest on the floor at its axle height (the contact margin lifts it by about a millimetre).
    assert robot.position[2] == pytest.approx(spec.start_height_m + desc.chassis_height_m, abs=0.003)
    assert abs(robot.pitch_rad) < math.radians(0.5) and robot.tilt_rad < math.radians(0.5)
    assert np.abs(data.qvel[robot.root_qvel:robot.root_qvel + 6]).max() < 0.01
    # A seat servo exactly on the robots whose seat pitches.
    assert (robot.seat_actuator is not None) == (desc.seat.mechanism == "pitch")
    # Derived dimensions against the compiled geometry (in the chassis frame).
    mujoco.mj_forward(model, data)
    origin, frame = _chassis_frame(model, data)
    geoms = _collision_geoms(model)

    def local(i):
        return frame.T @ (data.geom_xpos[i] - origin)

    flippers = [i for n, i in geoms.items() if n.startswith(("front_", "rear_"))]
    # Flipper geoms are all aligned with y (cylinders along y, plates tilted about y): size[1] is the half width.
    assert max(abs(local(i)[1]) + model.geom_size[i][1] for i in flippers) == pytest.approx(desc.width_m / 2,
                                                                                        abs=1e-5)
    pulleys = [geoms[f"track_{s}_{e}"] for s in ("left", "right") for e in ("front", "rear")]
    assert max(abs(local(i)[0]) + model.geom_size[i][0] for i in pulleys) == pytest.approx(
        desc.track_half_length_m, abs=1e-5)
    belt = geoms["track_left_belt"]
    assert local(belt)[2] - model.geom_size[belt][2] == pytest.approx(-desc.tracks.pulley_radius_m, abs=1e-6)
    c = model.body("chassis").id
    # robot_mjcf writes 6 significant digits: an imported mass (the Markhor's chassis, 129.3953 kg) loses up to
    # half a unit of the 6th digit there, a relative 5e-6
    assert model.body_subtreemass[c] == pytest.approx(desc.total_mass_kg + BACKREST_KG, rel=5e-6, abs=1e-6)
    assert model.body_mass[model.body("passenger").id] == pytest.approx(desc.passenger.mass_kg, abs=1e-9)


def test_the_presets_differ_where_they_say():
    bfree, chair = load_robot("b-free"), load_robot("tracked-chair")
    assert robot_presets().keys() >= {"b-free", "tracked-chair"}
    assert bfree.width_m == pytest.approx(0.81) and chair.width_m == pytest.approx(0.70)
    assert bfree.total_mass_kg == pytest.approx(84.0) and chair.total_mass_kg == pytest.approx(210.0)
    assert chair.seat.mechanism == "pitch" and bfree.seat.mechanism == "fixed"
    assert chair.passenger.range_kg == (40.0, 120.0)
    assert load_robot() == bfree and load_robot(None) == bfree and load_robot(chair) is chair


@pytest.mark.parametrize("base", ["b-free", "tracked-chair"])
def test_a_cushion_preset_is_its_base_with_a_cushion_and_the_same_fingerprint(base):
    plain, cushioned = load_robot(base), load_robot(f"{base}-cushion")
    assert cushioned.seat.cushion_hz == 4.5 and cushioned.seat.cushion_damping_ratio == 0.4
    assert plain.seat.cushion_hz == 0
    same = dataclasses.replace(cushioned, name=plain.name, source=plain.source,
                               seat=dataclasses.replace(cushioned.seat, cushion_hz=0.0,
                                                        cushion_damping_ratio=plain.seat.cushion_damping_ratio))
    assert same == plain  # nothing else differs
    assert cushioned.fingerprint() == plain.fingerprint()  # its base's controllers run on it


# --- files ----------------------------------------------------------------------------------------
def _toml_value(value) -> str:
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))


def _toml(data: dict) -> str:
    top = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [f"\n[{k}]\n" + "\n".join(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
              for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n" + "\n".join(tables) + "\n"


def _floats(f: dataclasses.Field, lo: float | None = None, hi: float | None = None,
            exclude_lo: bool = False, exclude_hi: bool = False) -> st.SearchStrategy[float]:
    """Floats inside the field's declared bounds, narrowed to [lo, hi] where given."""
    b = field_bounds(f)
    low = b["ge"] if b["ge"] is not None else b["gt"]
    high = b["le"] if b["le"] is not None else b["lt"]
    ex_lo, ex_hi = b["gt"] is not None, b["lt"] is not None
    if lo is not None and lo >= low:
        low, ex_lo = lo, exclude_lo
    if hi is not None and hi <= high:
        high, ex_hi = hi, exclude_hi
    return st.floats(low, high, exclude_min=ex_lo, exclude_max=ex_hi, allow_nan=False, allow_infinity=False)


def _field(cls, name: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(cls) if f.name == name)


@st.composite
def descriptions(draw) -> RobotDescription:
    """Any valid description: every field inside its bounds, the cross-field rules kept."""
    values: dict[str, dict] = {}
    for key, cls in SECTIONS.items():
        hints = typing.get_type_hints(cls)
        table = {}
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            if typing.get_origin(hint) is typing.Literal:
                table[f.name] = draw(st.sampled_from(typing.get_args(hint)))
            elif typing.get_origin(hint) is tuple:
                table[f.name] = tuple(sorted(draw(st.lists(_floats(f), min_size=2, max_size=2))))
            else:
                table[f.name] = draw(_floats(f))
        values[key] = table
    t, fl, ch = values["tracks"], values["flippers"], values["chassis"]
    chassis_min = field_bounds(_field(SECTIONS["chassis"], "width_m"))["ge"]
    t["gauge_m"] = draw(_floats(_field(SECTIONS["tracks"], "gauge_m"), lo=t["width_m"] + chassis_min + 1e-9))
    ch["width_m"] = draw(_floats(_field(SECTIONS["chassis"], "width_m"), hi=t["gauge_m"] - t["width_m"]))
    r = t["pulley_radius_m"]
    fl["tip_radius_m"] = draw(_floats(_field(SECTIONS["flippers"], "tip_radius_m"), hi=r, exclude_hi=True))
    fl["length_m"] = draw(_floats(_field(SECTIONS["flippers"], "length_m"), lo=r - fl["tip_radius_m"],
                                  exclude_lo=True))
    # On the chassis and above the ground (RobotDescription._check_placement), the passenger in its range.
    half = ch["length_m"] / 2
    seat, passenger, cameras = values["seat"], values["passenger"], values["cameras"]
    ch["z_m"] = draw(_floats(_field(SECTIONS["chassis"], "z_m"), lo=-r + ch["height_m"] / 2,
                             hi=1.5 - 0.04 - ch["height_m"] / 2))
    seat["z_m"] = draw(_floats(_field(SECTIONS["seat"], "z_m"), lo=ch["z_m"] + ch["height_m"] / 2 + 0.04))
    seat["x_m"] = draw(_floats(_field(SECTIONS["seat"], "x_m"), lo=-half, hi=half))
    passenger["com_x_m"] = draw(_floats(_field(SECTIONS["passenger"], "com_x_m"), lo=-half, hi=half))
    ch["battery_x_m"] = draw(_floats(_field(SECTIONS["chassis"], "battery_x_m"), lo=-half, hi=half))
    ch["battery_z_m"] = draw(_floats(_field(SECTIONS["chassis"], "battery_z_m"), lo=-r))
    cameras["imu_z_m"] = draw(_floats(_field(SECTIONS["cameras"], "imu_z_m"), lo=-r))
    lo, hi = passenger["range_kg"]
    passenger["mass_kg"] = draw(_floats(_field(SECTIONS["passenger"], "mass_kg"), lo=lo, hi=hi))
    name = draw(st.text(st.sampled_from("abcxyz-_ 0189'\"\\"), min_size=1, max_size=12))
    source = draw(st.text(st.sampled_from("abc ,.()'\"\\\t"), max_size=20))
    return from_dict({"name": name, "source": source, **values})


def test_a_toml_file_written_from_to_dict_loads_back_equal(tmp_path):
    for name in sorted(robot_presets()):
        desc = load_robot(name)
        path = tmp_path / f"{name}-copy.toml"
        path.write_text(_toml(desc.to_dict()))
        assert load_robot(path) == desc
        assert load_robot(str(path)) == desc
    changed = _replace(load_robot("tracked-chair"), "passenger", mass_kg=101.5, range_kg=(50.0, 110.0))
    path = tmp_path / "changed.toml"
    path.write_text(_toml(changed.to_dict()))
    assert load_robot(path) == changed != load_robot("tracked-chair")


@PROPERTY
@given(desc=descriptions())
def test_any_valid_description_round_trips_through_toml(tmp_path_factory, desc):
    path = tmp_path_factory.mktemp("robot") / "r.toml"
    path.write_text(_toml(desc.to_dict()), encoding="utf-8")
    assert from_dict(tomllib.loads(path.read_text(encoding="utf-8"))) == desc
    assert from_dict(desc.to_dict()) == desc
    assert from_dict(tomllib.loads(to_toml(desc))) == desc  # what robots --show prints
    try:  # the loader also settles it: in-range servo gains may still be more than the step integrates
        assert load_robot(path) == desc
    except ValueError as exc:
        assert str(path) in str(exc) and "cannot be simulated" in str(exc), exc


def _bfree_data() -> dict:
    return load_robot("b-free").to_dict()


def _with(section: str, key: str, value) -> dict:
    data = _bfree_data()
    data[section][key] = value
    return data


BAD_FILES = [
    # (what, file text, strings its message must contain)
    ("unknown table", _toml({**_bfree_data(), "wheels": {"count": 4.0}}), ["'wheels'", "allowed"]),
    ("unknown key", _toml(_with("tracks", "colour", "red")), ["[tracks]", "'colour'", "axle_spacing_m"]),
    ("wrong type", _toml(_with("tracks", "mass_kg", "heavy")), ["[tracks]", "mass_kg", "'heavy'"]),
    ("bool for a number", _toml(_with("servos", "torque_nm", True)), ["[servos]", "torque_nm", "True"]),
    ("out of range", _toml(_with("tracks", "pulley_radius_m", 0.5)), ["[tracks]", "pulley_radius_m", "0.5",
                                                                        "0.25"]),
    ("bad choice", _toml(_with("seat", "mechanism", "tilt")), ["[seat]", "mechanism", "'tilt'", "'pitch'"]),
    ("range of one", _toml(_with("passenger", "range_kg", [40.0])), ["[passenger]", "range_kg"]),
    ("a table that is a value", _toml({**_bfree_data(), "tracks": 3.0}), ["[tracks]", "3.0"]),
    ("invalid TOML", "[tracks\naxle_spacing_m = 0.7\n", ["not valid TOML"]),
    ("not TOML at all", "<mujoco/>", ["not valid TOML"]),
]
CROSS_FIELD = [
    # Rules between fields, checked by RobotDescription itself.
    ("range reversed", _toml(_with("passenger", "range_kg", [120.0, 40.0])), ["range_kg", "120.0"]),
    ("tip = pulley", _toml(_with("flippers", "tip_radius_m", 0.1)), ["flippers.tip_radius_m=0.1",
                                                                      "pulley_radius_m=0.1"]),
    ("tip > pulley", _toml(_with("flippers", "tip_radius_m", 0.15)), ["flippers.tip_radius_m=0.15"]),
    ("chassis too wide", _toml(_with("chassis", "width_m", 0.43)), ["chassis.width_m=0.43", "gauge_m=0.54"]),
    ("empty name", _toml({**_bfree_data(), "name": ""}), ["name=''"]),
]


def _refusal(tmp_path, text: str) -> tuple[Path, str]:
    path = tmp_path / "bad robot.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        load_robot(path)
    message = str(err.value)
    assert "\n" not in message, message
    return path, message


@pytest.mark.parametrize(("what", "text", "needles"), BAD_FILES + CROSS_FIELD,
                         ids=[b[0] for b in BAD_FILES + CROSS_FIELD])
def test_a_bad_robot_file_is_refused_in_one_line_naming_what_is_wrong(tmp_path, what, text, needles):
    _, message = _refusal(tmp_path, text)
    for needle in needles:
        assert needle in message, (needle, message)


@pytest.mark.parametrize(("what", "text"), [b[:2] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES])
def test_a_bad_robot_file_is_refused_naming_the_file(tmp_path, what, text):
    path, message = _refusal(tmp_path, text)
    assert str(path) in message, message


@pytest.mark.parametrize(("what", "text"), [b[:2] for b in CROSS_FIELD], ids=[b[0] for b in CROSS_FIELD])
def test_a_file_breaking_a_cross_field_rule_is_refused_naming_the_file(tmp_path, what, text):
    path, message = _refusal(tmp_path, text)
    assert str(path) in message, message


@pytest.mark.parametrize(("section", "key", "value"), [
    ("flippers", "pair_mass_kg", 1e-13),  # MuJoCo refuses a body this light (mjMINVAL)
    ("flippers", "pair_mass_kg", 0.0),
    ("chassis", "mass_kg", 2.225073858507203e-309),  # CI's draw: accepted as > 0, then refused by MuJoCo
    ("tracks", "mass_kg", 7.541889482419967e-104),
    ("seat", "mass_kg", 1e-13),
    ("seat", "servo_speed_rad_s", 1e-310),  # damping = torque / speed overflows to inf
    ("seat", "servo_speed_rad_s", 0.0),
])
def test_values_that_would_break_the_compiled_model_are_refused_by_the_description(section, key, value):
    with pytest.raises(ValueError, match=rf"\[{section}\] {key}={value!r} is out of range"):
        from_dict(_with(section, key, value))
    smallest = field_bounds(_field(SECTIONS[section], key))["ge"]
    desc = _replace(load_robot("tracked-chair"), section, **{key: smallest})
    model, data = _compile(robot_mjcf(desc))
    assert np.all(np.isfinite(model.dof_damping))
    mujoco.mj_step(model, data, nstep=10)
    assert np.all(np.isfinite(data.qpos))


def test_an_unreadable_path_or_unknown_name_is_refused_naming_it(tmp_path):
    missing = tmp_path / "nowhere" / "robot.toml"
    with pytest.raises(ValueError, match="cannot be read") as err:
        load_robot(missing)
    assert str(missing) in str(err.value) and "\n" not in str(err.value)
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(ValueError, match="cannot be read") as err:
        load_robot(folder)
    assert str(folder) in str(err.value)
    for bad in ("no-such-robot", "b_free", "B-Free", "", 3, Path("robot.xml")):
        with pytest.raises(ValueError) as err:
            load_robot(bad)
        message = str(err.value)
        assert repr(bad) in message and "b-free" in message and "tracked-chair" in message, message
        assert "\n" not in message


def test_from_dict_refuses_non_tables_and_bad_descriptions_name_the_field():
    with pytest.raises(ValueError, match=r"expected a table"):
        from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"name=''"):
        from_dict({**_bfree_data(), "name": ""})
    with pytest.raises(ValueError, match=r"missing source, tracks, .*cameras; every key and table is required"):
        from_dict({"name": "x"})
    short = _with("tracks", "pulley_radius_m", 0.25)
    short["flippers"].update(tip_radius_m=0.05, length_m=0.1)
    with pytest.raises(ValueError, match=r"flippers.length_m=0.1 is too short"):
        from_dict(short)
    with pytest.raises(ValueError, match=r"robot tracks=.* is not a Tracks"):
        dataclasses.replace(load_robot("b-free"), tracks={"mass_kg": 4.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"robot source=3 must be text"):
        from_dict({**_bfree_data(), "source": 3})
    # Integers are fine for numbers (TOML writes 4, not 4.0) and come back as floats.
    desc = from_dict(_with("tracks", "mass_kg", 4))
    assert desc.tracks.mass_kg == 4.0 and isinstance(desc.tracks.mass_kg, float)
    assert desc == load_robot("b-free")


# --- any valid description compiles --------------------------------------------------------------
@PROPERTY
@given(desc=descriptions())
def test_any_valid_description_compiles_to_a_model_with_its_masses(desc):
    model, data = _compile(robot_mjcf(desc))
    for array in (model.dof_damping, model.actuator_gainprm, model.actuator_biasprm, model.geom_size,
                  model.body_inertia, model.body_mass, data.qacc, data.xpos):
        assert np.all(np.isfinite(array))
    body = {n: model.body(n).id for n in ("chassis", "passenger", *(s.body for s in desc.flipper_servos))}
    # Written with 6 significant digits: masses agree to about 1e-6 relative.
    assert model.body_subtreemass[body["chassis"]] == pytest.approx(desc.total_mass_kg + BACKREST_KG, rel=1e-5)
    assert model.body_mass[body["passenger"]] == pytest.approx(desc.passenger.mass_kg, rel=1e-5)
    for servo in desc.flipper_servos:  # a pair's body, or one flipper's (half a pair)
        share = len(servo.sides) / 2
        assert model.body_mass[body[servo.body]] == pytest.approx(desc.flippers.pair_mass_kg * share, rel=1e-5)
    assert (desc.seat.mechanism == "pitch") == ("seat_pitch" in {model.actuator(i).name for i in range(model.nu)})
    if desc.seat.mechanism == "pitch":
        frame = model.body("seat_frame").id
        assert model.body_subtreemass[frame] == pytest.approx(
            desc.seat.mass_kg + BACKREST_KG + desc.passenger.mass_kg, rel=1e-5)


# --- fingerprint -----------------------------------------------------------------------------------
@PROPERTY
@given(share=st.floats(0.0, 1.0), low=st.floats(0.1, 100.0), name=st.text(min_size=1, max_size=8),
       source=st.text(max_size=20), robot=st.sampled_from(["b-free", "tracked-chair"]))
def test_fingerprint_ignores_the_passengers_mass_and_the_texts(share, low, name, source, robot):
    base = load_robot(robot)
    mass = min(low + share * 50.0, low + 50.0)
    other = dataclasses.replace(_replace(base, "passenger", mass_kg=mass, range_kg=(low, low + 50.0)),
                                name=name, source=source)
    assert other.fingerprint() == base.fingerprint()
    lo, hi = base.passenger.range_kg
    inside = lo + share * (hi - lo)
    assert base.with_passenger(inside).fingerprint() == base.fingerprint()
    if not lo <= mass <= hi:
        with pytest.raises(ValueError, match=r"mass_kg=.* is outside this robot's range_kg"):
            base.with_passenger(mass)


def _nudged(desc: RobotDescription, section: str, key: str) -> RobotDescription:
    """``desc`` with one number moved slightly (up, or down where up is not allowed)."""
    value = getattr(getattr(desc, section), key)
    for new in (value * 1.01 + 1e-3, value * 0.99 - 1e-3):
        try:
            return _replace(desc, section, **{key: new})
        except ValueError:
            continue
    raise AssertionError(f"cannot move {section}.{key}={value}")


NOT_THE_MACHINE = {("passenger", "mass_kg"), ("seat", "cushion_hz"), ("seat", "cushion_damping_ratio")}
"""What the fingerprint leaves out: what sits on the seat."""
DIMENSIONS = [(s, f.name) for s, cls in SECTIONS.items() for f in dataclasses.fields(cls)
              if f.type in ("float", float) and (s, f.name) not in NOT_THE_MACHINE]


@pytest.mark.parametrize("robot", ["b-free", "tracked-chair"])
def test_fingerprint_changes_with_every_dimension(robot):
    base = load_robot(robot)
    # all but the passenger's mass and range, the seat's mechanism and its cushion, the flippers' topology
    assert len(DIMENSIONS) == sum(len(dataclasses.fields(c)) for c in SECTIONS.values()) - 6
    assert _replace(base, "seat", cushion_hz=4.5).fingerprint() == base.fingerprint()
    seen = {base.fingerprint()}
    for section, key in DIMENSIONS:
        fp = _nudged(base, section, key).fingerprint()
        assert fp not in seen, (section, key)
        seen.add(fp)
    other = "fixed" if base.seat.mechanism == "pitch" else "pitch"
    assert _replace(base, "seat", mechanism=other).fingerprint() not in seen
    assert _replace(base, "flippers", topology="four").fingerprint() not in seen
    assert base.with_passenger(base.passenger.mass_kg, com_dz_m=0.05).fingerprint() != base.fingerprint()
    assert load_robot("b-free").fingerprint() != load_robot("tracked-chair").fingerprint()
    assert len(base.fingerprint()) == 12 and base.fingerprint() == load_robot(robot).fingerprint()


@pytest.mark.parametrize("name", ['Bob "the chair"', "a&b", "a&quot;b", "x<y>", "it's", "b-free"])
def test_the_compiled_model_carries_the_robots_name_whatever_its_characters(name):
    desc = dataclasses.replace(load_robot("b-free"), name=name)
    model = mujoco.MjModel.from_xml_string(robot_mjcf(desc))
    assert model.names.split(b"\0")[0].decode() == name
    _compile(robot_mjcf(desc))  # and inside a scene
