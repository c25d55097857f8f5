"""Robot files never fill themselves in (issue 30): every key is stated, the parts fit together, the
physics step can integrate the robot, the passenger is within its range, and every refusal names the
file. Each case here was accepted (or named no file) before."""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from flipper_rl.cli.app import app
from flipper_rl.sim import robot_settle
from flipper_rl.sim.robot_description import FEATURES, SECTIONS, load_robot, robot_presets
from flipper_rl.sim.robot_passenger import PASSENGER_KG, check_passenger_kg
from flipper_rl.sim.robot_text import differences, to_toml

PRESET_FINGERPRINTS = {"b-free": "a4f66275642b", "b-free-cushion": "a4f66275642b",
                       "tracked-chair": "b2996f81658f", "tracked-chair-cushion": "b2996f81658f",
                       "markhor": "149f95e9b531", "b-free-four": "a49b24642f47",
                       "markhor-four": "207daea2d35e", "tracked-chair-cushion-tilt45": "62f9e23f96be"}
"""Each preset's fingerprint: the first four as recorded before issue 30's changes, the Markhor's as
imported on 2026-12-24 (docs/robots.md), b-free-four's and markhor-four's as added with flipper
topologies, tracked-chair-cushion-tilt45's as added on 2026-12-25 (its cameras alone differ); none must move."""
runner = CliRunner()


def _text(robot: str = "b-free", drop: tuple[str, str] | None = None, **changes) -> str:
    """A preset's complete file (``robots --show``), less ``drop`` = (table, key), with ``changes``
    (``"table.key": value``) written over it."""
    data = tomllib.loads(to_toml(load_robot(robot)))
    for dotted, value in changes.items():
        table, key = dotted.split(".")
        data[table][key] = value
    if drop is not None:
        data[drop[0]].pop(drop[1])
    lines = [f"name = {json.dumps(data['name'])}", f"source = {json.dumps(data['source'])}"]
    for table in SECTIONS:
        lines += [f"[{table}]"] + [f"{k} = {json.dumps(v)}" for k, v in data[table].items()]
    return "\n".join(lines) + "\n"


def _refused(tmp_path: Path, text: str | bytes) -> str:
    path = tmp_path / "my robot.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ValueError) as err:
        load_robot(path)
    message = str(err.value)
    assert "\n" not in message and str(path) in message, message
    return message


def test_the_presets_keep_their_descriptions_and_fingerprints():
    assert {name: load_robot(name).fingerprint() for name in robot_presets()} == PRESET_FINGERPRINTS
    assert differences(load_robot("b-free"), load_robot("b-free-cushion")) == []  # the cushion is not the machine
    assert differences(load_robot("tracked-chair-cushion"), load_robot("tracked-chair-cushion-tilt45")) == [
        "cameras.tilt_deg=20.0 vs 45.0"]  # only the cameras


@pytest.mark.parametrize("text", ["", "# a robot\n# (to be written)\n", "\n\n"], ids=["empty", "comments", "blank"])
def test_an_empty_file_is_refused_naming_it(tmp_path, text):
    assert "is empty (or only comments)" in _refused(tmp_path, text)


def test_a_file_without_a_table_or_the_name_is_refused_naming_what_is_missing(tmp_path):
    full = _text()
    no_tracks = re.sub(r"\[tracks\]\n(?:[^\[]*\n)", "", full)
    assert "missing tracks" in _refused(tmp_path, no_tracks)
    assert "missing name" in _refused(tmp_path, full.replace('name = "b-free"\n', ""))
    assert "missing source" in _refused(tmp_path, re.sub(r"source = .*\n", "", full))


REQUIRED = [(t, f.name) for t, cls in SECTIONS.items() for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING]


@pytest.mark.parametrize(("table", "key"), REQUIRED, ids=[f"{t}.{k}" for t, k in REQUIRED])
def test_every_key_without_a_schema_default_is_required(tmp_path, table, key):
    message = _refused(tmp_path, _text("tracked-chair", drop=(table, key)))
    assert f"[{table}] is missing {key}" in message, message


FEATURE_KEYS = [(t, switch, on, key) for t, features in FEATURES.items() for switch, _off, keys in features
                for key in keys for on in [{"battery_kg": 30.0, "mechanism": "pitch", "cushion_hz": 4.5}[switch]]]


@pytest.mark.parametrize(("table", "switch", "on", "key"), FEATURE_KEYS, ids=[f[3] for f in FEATURE_KEYS])
def test_a_features_keys_may_be_left_out_only_while_it_is_off(tmp_path, table, switch, on, key):
    off = load_robot("b-free")
    assert getattr(getattr(off, table), switch) != on
    path = tmp_path / "off.toml"
    path.write_text(_text("b-free", drop=(table, key)))
    assert load_robot(path) == off  # the schema default, which --show writes out
    message = _refused(tmp_path, _text("b-free", drop=(table, key), **{f"{table}.{switch}": on}))
    assert f"[{table}] is missing {key}" in message


@pytest.mark.parametrize(("changes", "needles"), [
    ({"chassis.height_m": 1.0, "chassis.z_m": 0.0},
     ["chassis bottom (chassis.z_m=0.0 - height_m=1.0 / 2)", "-0.5 m", "below the ground", ">= -0.1"]),
    ({"seat.x_m": 0.6}, ["seat.x_m=0.6", "off the chassis", "+-0.4"]),
    ({"passenger.com_x_m": -0.7}, ["passenger.com_x_m=-0.7", "off the chassis"]),
    ({"chassis.battery_kg": 200.0, "chassis.battery_x_m": 0.8}, ["chassis.battery_x_m=0.8", "off the chassis"]),
    ({"chassis.battery_kg": 20.0, "chassis.battery_z_m": -0.2}, ["chassis.battery_z_m is at -0.2 m", "below"]),
    ({"cameras.imu_z_m": -0.15}, ["cameras.imu_z_m is at -0.15 m", "below the ground"]),
    ({"seat.z_m": 0.18}, ["seat.z_m=0.18", "inside the chassis"]),
    ({"passenger.mass_kg": 80.0}, ["[passenger]", "mass_kg=80.0", "range_kg=(22.0, 22.0)"]),
], ids=["chassis-below-floor", "seat-off", "passenger-off", "battery-beside", "battery-below", "imu-below",
        "seat-in-chassis", "passenger-outside-range"])
def test_parts_that_do_not_fit_together_are_refused(tmp_path, changes, needles):
    message = _refused(tmp_path, _text("b-free", **changes))
    for needle in needles:
        assert needle in message, (needle, message)


@pytest.mark.parametrize("servos", [{"servos.kp_nm_per_rad": 1e6, "servos.damping_nms_per_rad": 1e-6},
                                    {"servos.damping_nms_per_rad": 1e-6},
                                    {"servos.kp_nm_per_rad": 1e6, "servos.damping_nms_per_rad": 1e-6,
                                     "servos.torque_nm": 1e5}])
def test_servos_the_physics_step_cannot_integrate_are_refused_naming_the_gains(tmp_path, servos):
    message = _refused(tmp_path, _text("b-free", **servos))
    assert "cannot be simulated at a 2.5 ms physics step" in message
    assert "kp_nm_per_rad=" in message and "damping_nms_per_rad=1e-06" in message, message


def test_the_settle_is_cached_by_machine_and_passenger(tmp_path):
    robot_settle._RESULTS.clear()
    load_robot("b-free")
    load_robot("b-free-cushion")  # the same machine, but a cushion: the physics differs
    assert len(robot_settle._RESULTS) == 2
    renamed = dataclasses.replace(load_robot("b-free"), name="another name", source="")
    assert load_robot(renamed) is renamed and len(robot_settle._RESULTS) == 2


def test_a_file_that_is_not_utf8_or_not_toml_is_refused_naming_it(tmp_path):
    assert "is not UTF-8 text" in _refused(tmp_path, _text().encode() + b"# caf\xe9\n")
    assert "is not valid TOML" in _refused(tmp_path, "[tracks\n")


def test_a_modified_copy_names_the_fields_that_differ(tmp_path):
    from flipper_rl.agents.policies.load import controller_factory

    path = tmp_path / "tracked-chair.toml"
    path.write_text(_text("tracked-chair", **{"servos.kp_nm_per_rad": 5000.0, "tracks.gauge_m": 0.48}))
    with pytest.raises(ValueError) as err:
        controller_factory("pretrained-passenger", robot=str(path))
    message = str(err.value)
    assert "not 'tracked-chair'" not in message, message
    assert "a robot also named 'tracked-chair'" in message
    assert "servos.kp_nm_per_rad=6000.0 vs 5000.0" in message and "tracks.gauge_m=0.47 vs 0.48" in message


@pytest.mark.parametrize("name", sorted(PRESET_FINGERPRINTS))
def test_robots_show_prints_every_value_and_loads_back_the_same_robot(tmp_path, name):
    result = runner.invoke(app, ["robots", "--show", name])
    assert result.exit_code == 0, result.output
    assert PRESET_FINGERPRINTS[name] in result.output.splitlines()[0]
    path = tmp_path / "shown.toml"
    path.write_text(result.output)
    desc = load_robot(path)
    assert desc == load_robot(name) and desc.fingerprint() == PRESET_FINGERPRINTS[name]
    data = tomllib.loads(result.output)
    assert all(set(data[t]) == {f.name for f in dataclasses.fields(c)} for t, c in SECTIONS.items())
    bad = runner.invoke(app, ["robots", "--show", "no-such-robot"])
    assert bad.exit_code != 0 and "--show" in bad.output and "no-such-robot" in bad.output


@settings(max_examples=60, deadline=None)
@given(mass=st.floats(PASSENGER_KG["ge"], PASSENGER_KG["le"]), low=st.floats(0.1, 200.0), span=st.floats(0.0, 100.0),
       trained=st.none() | st.tuples(st.floats(0.1, 100.0), st.floats(100.0, 200.0)), allow=st.booleans())
def test_a_requested_passenger_is_within_the_robots_and_the_policys_range(mass, low, span, trained, allow):
    chair = load_robot("tracked-chair")
    high = min(low + span, PASSENGER_KG["le"])
    robot = dataclasses.replace(chair, passenger=dataclasses.replace(chair.passenger, mass_kg=low,
                                                                     range_kg=(low, high)))
    inside = low <= mass <= high and (trained is None or trained[0] <= mass <= trained[1])
    if inside or allow:
        assert check_passenger_kg(robot, mass, trained, allow_outside_range=allow) == mass
    else:
        with pytest.raises(ValueError, match=r"passenger_kg=.* is outside .*allow_outside_range=True"):
            check_passenger_kg(robot, mass, trained)


def test_a_passenger_mass_no_robot_takes_is_refused_even_when_allowed():
    for bad in (0.0, 250.0, float("nan"), "80"):
        with pytest.raises(ValueError, match="passenger_kg="):
            check_passenger_kg(load_robot("tracked-chair"), bad, allow_outside_range=True)


def test_eval_refuses_a_passenger_outside_the_robots_range_unless_allowed():
    args = ["eval", "--policy", "scripted", "--robot", "tracked-chair", "--passenger-kg", "150", "--episodes", "1"]
    refused = runner.invoke(app, args)
    assert refused.exit_code != 0 and "--passenger-kg=150.0 is outside robot 'tracked-chair'" in refused.output
    assert "--allow-passenger-outside-range" in refused.output
    allowed = runner.invoke(app, [*args, "--allow-passenger-outside-range"])
    assert allowed.exit_code == 0, allowed.output


def test_only_the_keys_of_an_optional_feature_have_a_schema_default():
    defaulted = {(t, f.name): f.default for t, cls in SECTIONS.items() for f in dataclasses.fields(cls)
                 if f.default is not dataclasses.MISSING}
    switches = {(t, switch): off for t, features in FEATURES.items() for switch, off, _ in features}
    needed = {(t, key) for t, features in FEATURES.items() for _, _, keys in features for key in keys}
    assert set(defaulted) == needed | (set(switches) & set(defaulted))
    assert all(defaulted[k] == off for k, off in switches.items() if k in defaulted)  # a switch defaults to off


@settings(max_examples=60, deadline=None)
@given(length=st.floats(0.2, 2.0), seat_x=st.floats(-0.8, 0.8), com_x=st.floats(-0.8, 0.8))
def test_the_seat_and_the_passenger_are_accepted_exactly_over_the_chassis(length, seat_x, com_x):
    assume(min(abs(abs(seat_x) - length / 2), abs(abs(com_x) - length / 2)) > 1e-9)  # clear of the edge's rounding
    base = load_robot("b-free")
    parts = {"chassis": dataclasses.replace(base.chassis, length_m=length),
             "seat": dataclasses.replace(base.seat, x_m=seat_x),
             "passenger": dataclasses.replace(base.passenger, com_x_m=com_x)}
    if abs(seat_x) <= length / 2 and abs(com_x) <= length / 2:
        assert dataclasses.replace(base, **parts).seat.x_m == seat_x
    else:
        with pytest.raises(ValueError, match=r"(seat\.x_m|passenger\.com_x_m)=.* is off the chassis"):
            dataclasses.replace(base, **parts)
