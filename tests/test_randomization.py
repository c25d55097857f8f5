"""Domain randomisation: ranges, draws, splits, presets and the sensor corruptions."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flipper_rl.sim import randomization as rz
from flipper_rl.sim.randomization import (
    NOMINAL,
    RANDOMIZATIONS,
    RANGE_LIMITS,
    DomainRandomization,
    Perturbation,
    imu_offsets,
    randomization,
)
from flipper_rl.sim.sensor_noise import FrameDropper, kinect_depth_noise
from flipper_rl.sim.terrain.base import checker_cell

OPTIONAL = ("passenger_kg", "passenger_com_dx_m", "passenger_com_dz_m")
BIASES = ("imu_gyro_bias_rad_s", "imu_accel_bias_mps2")
GROUPS = {  # the fields each preset may change, written out here rather than read from the module
    "none": set(),
    "sensors": {"depth_noise", "depth_hole_fraction", "depth_drop_prob", "imu_gyro_noise_std_rad_s",
                "imu_accel_noise_std_mps2", "imu_gyro_bias_rad_s", "imu_accel_bias_mps2"},
    "actuation": {"servo_strength_scale", "servo_speed_scale", "belt_speed_scale", "action_delay_s",
                  "friction_scale"},
    "passenger": {"passenger_kg", "passenger_com_dx_m", "passenger_com_dz_m"},
}
GROUPS["full"] = set().union(*GROUPS.values())
PROPERTY = settings(max_examples=50, deadline=None)


@st.composite
def a_range(draw, name: str):
    lo, hi = RANGE_LIMITS[name]
    a = draw(st.floats(lo, hi))
    b = a if draw(st.booleans()) else draw(st.floats(lo, hi))  # degenerate ranges half the time
    return (min(a, b), max(a, b))


@st.composite
def randomizations(draw):
    kw = {}
    for name in RANGE_LIMITS:
        kw[name] = None if name in OPTIONAL and draw(st.booleans()) else draw(a_range(name))
    return DomainRandomization(**kw, depth_noise=draw(st.booleans()),
                               split=draw(st.sampled_from(["all", "train", "heldout"])))


def parity(d: DomainRandomization, p: Perturbation) -> int | None:
    """Checker parity of a draw, computed here from the brief's rule, not by the module."""
    cells = [checker_cell(v, r) for v, r in ((p.passenger_kg, d.passenger_kg), (p.friction_scale, d.friction_scale))
             if r is not None and r[0] < r[1]]
    return sum(cells) % 2 if cells else None


# --- draws ---------------------------------------------------------------------------------
@PROPERTY
@given(randomizations(), st.integers(0, 2**32 - 1))
def test_draw_lies_in_its_ranges_and_split(d, seed):
    p = d.draw(np.random.default_rng(seed))
    for name in RANGE_LIMITS:
        r, v = getattr(d, name), getattr(p, name)
        if name in BIASES:
            assert len(v) == 3 and all(abs(x) <= r[1] for x in v), name
        elif r is None:
            assert v == (None if name == "passenger_kg" else 0.0), name
        else:
            assert r[0] <= v <= r[1], name
    assert p.depth_noise == d.depth_noise
    want = {"train": 0, "heldout": 1}.get(d.split)
    if want is not None and parity(d, p) is not None:
        assert parity(d, p) == want


@PROPERTY
@given(randomizations(), st.integers(0, 2**32 - 1))
def test_draw_is_reproducible_from_the_seed(d, seed):
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    assert [d.draw(a) for _ in range(3)] == [d.draw(b) for _ in range(3)]


def test_different_seeds_give_different_draws():
    d = DomainRandomization()
    assert d.draw(np.random.default_rng(1)) != d.draw(np.random.default_rng(2))


def test_biases_are_symmetric_and_scaled_by_the_drawn_bound():
    d = replace_fixed(imu_gyro_bias_rad_s=(0.1, 0.1), imu_accel_bias_mps2=(0.0, 1.0))
    rng = np.random.default_rng(0)
    gyro = np.array([d.draw(rng).imu_gyro_bias_rad_s for _ in range(2000)])
    assert abs(gyro).max() <= 0.1 and abs(gyro).max() > 0.095  # U(-0.1, 0.1) per axis
    assert abs(gyro.mean()) < 0.01 and (gyro < 0).mean() > 0.4
    assert abs(gyro.std() - 0.1 / math.sqrt(3)) < 0.005


def replace_fixed(**kw) -> DomainRandomization:
    return dataclasses.replace(RANDOMIZATIONS["none"], **kw)


def draws(d: DomainRandomization, n: int = 400, seed: int = 0) -> list[Perturbation]:
    rng = np.random.default_rng(seed)
    return [d.draw(rng) for _ in range(n)]


@pytest.mark.parametrize("base", [
    DomainRandomization(),  # both axes
    randomization("passenger"),  # mass alone
    randomization("actuation"),  # friction alone
    DomainRandomization(passenger_kg=(80.0, 80.0)),  # mass fixed: friction alone
])
def test_train_and_heldout_take_disjoint_checker_cells(base):
    def cells(p: Perturbation) -> tuple[int, ...]:
        return tuple(checker_cell(v, r) for v, r in ((p.passenger_kg, base.passenger_kg),
                                                      (p.friction_scale, base.friction_scale))
                     if r is not None and r[0] < r[1])

    train = {cells(p) for p in draws(dataclasses.replace(base, split="train"))}
    held = {cells(p) for p in draws(dataclasses.replace(base, split="heldout"))}
    both = [cells(p) for p in draws(base)]
    assert train.isdisjoint(held)
    assert {sum(c) % 2 for c in train} == {0} and {sum(c) % 2 for c in held} == {1}
    assert train | held == set(both)  # the halves together cover every cell "all" reaches
    assert 0.4 < np.mean([sum(c) % 2 for c in both]) < 0.6  # "all" draws both parities, evenly


def test_split_restricts_nothing_without_a_non_degenerate_axis():
    d = randomization("sensors")  # passenger None, friction fixed
    for split in ("train", "heldout"):
        assert draws(dataclasses.replace(d, split=split), 20) == draws(d, 20)


def test_split_draw_gives_up_after_its_budget(monkeypatch):
    monkeypatch.setattr(rz, "MAX_SPLIT_TRIES", 0)
    with pytest.raises(RuntimeError, match="split='train'"):
        randomization("full", "train").draw(np.random.default_rng(0))


def test_draw_refuses_a_non_generator():
    with pytest.raises(ValueError, match="rng"):
        DomainRandomization().draw(np.random.RandomState(0))


# --- validation ----------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "value"), [
    ("passenger_kg", (120.0, 40.0)),  # lo > hi
    ("passenger_com_dz_m", (0.2, 0.1)),
    ("friction_scale", (0.2, 1.0)),  # below the limit
    ("passenger_kg", (0.0, 250.0)),  # above
    ("passenger_com_dx_m", (-0.3, 0.0)),
    ("action_delay_s", (0.0, float("nan"))),
    ("belt_speed_scale", (1.0, float("inf"))),
    ("servo_speed_scale", "0.8,1.2"),  # wrong type
    ("servo_strength_scale", (1.0,)),  # wrong length
    ("imu_gyro_bias_rad_s", (True, 0.1)),
    ("friction_scale", None),  # only the passenger ranges may be None
    ("depth_noise", 1),
    ("split", "test"),
    ("split", None),
])
def test_bad_values_raise_naming_the_field(name, value):
    with pytest.raises(ValueError, match=name) as err:
        DomainRandomization(**{name: value})
    if name == "split":
        assert "heldout" in str(err.value)  # says what is allowed


@PROPERTY
@given(st.sampled_from(list(RANGE_LIMITS)), st.data())
def test_values_past_the_absolute_limits_raise(name, data):
    lo, hi = RANGE_LIMITS[name]
    bad = data.draw(st.one_of(st.floats(max_value=lo, exclude_max=True, allow_infinity=False),
                              st.floats(min_value=hi, exclude_min=True, allow_infinity=False)))
    inside = (lo + hi) / 2
    with pytest.raises(ValueError, match=name):
        DomainRandomization(**{name: (min(bad, inside), max(bad, inside))})


def test_perturbation_validates_its_values():
    with pytest.raises(ValueError, match="friction_scale"):
        Perturbation(friction_scale=5.0)
    with pytest.raises(ValueError, match="imu_accel_bias_mps2"):
        Perturbation(imu_accel_bias_mps2=(0.0, 0.0))


def test_perturbation_as_dict_round_trips_through_json():
    p = DomainRandomization().draw(np.random.default_rng(3))
    d = json.loads(json.dumps(p.as_dict()))
    assert Perturbation(**d) == p and d["imu_gyro_bias_rad_s"] == list(p.imu_gyro_bias_rad_s)
    assert NOMINAL == Perturbation() and NOMINAL.passenger_kg is None and NOMINAL.friction_scale == 1.0


def test_imu_offsets_order_gyro_then_accel():
    p = Perturbation(imu_gyro_bias_rad_s=(0.01, 0.02, 0.03), imu_accel_bias_mps2=(0.1, 0.2, 0.3),
                     imu_gyro_noise_std_rad_s=0.04, imu_accel_noise_std_mps2=0.5)
    bias, std = imu_offsets(p)
    np.testing.assert_array_equal(bias, [0.01, 0.02, 0.03, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(std, [0.04] * 3 + [0.5] * 3)
    assert [a.tolist() for a in imu_offsets(NOMINAL)] == [[0.0] * 6, [0.0] * 6]


# --- presets -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(GROUPS))
def test_presets_randomise_only_their_group(name):
    d = RANDOMIZATIONS[name]
    ps = draws(d, 50, seed=7)
    changed = {f.name for f in dataclasses.fields(Perturbation)
               if any(getattr(p, f.name) != getattr(NOMINAL, f.name) for p in ps)}
    assert changed == GROUPS[name]
    assert d.split == "all"


def test_preset_none_draws_nominal_and_full_is_the_default():
    assert all(p == NOMINAL for p in draws(RANDOMIZATIONS["none"], 20))
    assert RANDOMIZATIONS["full"] == DomainRandomization()


@pytest.mark.parametrize("split", ["all", "train", "heldout"])
def test_randomization_by_name_sets_the_split(split):
    for name, preset in RANDOMIZATIONS.items():
        d = randomization(name, split)
        assert d.split == split and dataclasses.replace(d, split="all") == preset
    assert randomization("full") == RANDOMIZATIONS["full"]


def test_unknown_preset_or_split_raises():
    with pytest.raises(ValueError, match=r"name='fancy'.*'none'.*'full'"):
        randomization("fancy")
    with pytest.raises(ValueError, match="split"):
        randomization("full", "test")


# --- Kinect depth noise ----------------------------------------------------------------------
def sigma(z: float) -> float:
    return 0.0012 + 0.0019 * (z - 0.4) ** 2


@pytest.mark.parametrize("z", [1.0, 3.0])
def test_kinect_noise_std_matches_the_model(z):
    img = np.full((200, 100), z, dtype=np.float32)
    out = kinect_depth_noise(img, np.random.default_rng(0), 0.0, 0.5, 4.5)
    assert abs(out.std() / sigma(z) - 1) < 0.05
    assert abs(out.mean() - z) < 5 * sigma(z) / math.sqrt(img.size)


@pytest.mark.parametrize("axial", [False, True])
def test_holes_appear_at_the_requested_fraction(axial):
    n, frac = 20000, 0.2
    out = kinect_depth_noise(np.full(n, 2.0), np.random.default_rng(1), frac, 0.5, 4.5, axial=axial)
    assert abs((out == 0).sum() - n * frac) < 5 * math.sqrt(n * frac * (1 - frac))


def test_noise_pushed_out_of_range_reads_zero():
    img = np.array([0.5] * 5000 + [4.5] * 5000, dtype=np.float32)
    out = kinect_depth_noise(img, np.random.default_rng(2), 0.0, 0.5, 4.5)
    assert 0.4 < (out == 0).mean() < 0.6  # about half of each edge is pushed out
    assert np.all((out == 0) | ((out >= 0.5) & (out <= 4.5)))


def test_no_reading_stays_no_reading_and_the_input_is_untouched():
    img = np.array([[0.0, 1.0, np.nan], [2.0, 0.0, 3.0]], dtype=np.float32)
    before = img.copy()
    out = kinect_depth_noise(img, np.random.default_rng(3), 0.0, 0.5, 4.5)
    np.testing.assert_array_equal(img, before)
    assert out.dtype == np.float32 and out.shape == img.shape and not np.shares_memory(out, img)
    assert out[0, 0] == 0 and out[1, 1] == 0 and out[0, 2] == 0
    assert np.all(out[[0, 1, 1], [1, 0, 2]] != img[[0, 1, 1], [1, 0, 2]])  # noise was added


def test_without_noise_or_holes_the_image_is_unchanged_and_draws_are_reproducible():
    img = np.linspace(0.6, 4.4, 50).reshape(5, 10).astype(np.float32)
    np.testing.assert_array_equal(kinect_depth_noise(img, np.random.default_rng(0), 0.0, 0.5, 4.5, False), img)
    a, b = (kinect_depth_noise(img, np.random.default_rng(9), 0.1, 0.5, 4.5) for _ in range(2))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(("kw", "name"), [({"hole_fraction": 1.5}, "hole_fraction"),
                                          ({"min_range_m": 0.0}, "min_range_m"),
                                          ({"max_range_m": 0.4}, "max_range_m")])
def test_kinect_noise_refuses_bad_arguments(kw, name):
    args = {"hole_fraction": 0.0, "min_range_m": 0.5, "max_range_m": 4.5} | kw
    with pytest.raises(ValueError, match=name):
        kinect_depth_noise(np.ones(3), np.random.default_rng(0), **args)


# --- dropped frames --------------------------------------------------------------------------
def frames(n: int) -> list[np.ndarray]:
    return [np.full((2, 2), float(i), dtype=np.float32) for i in range(n)]


def test_frame_dropper_with_p1_repeats_the_first_frame():
    drop, rng = FrameDropper(), np.random.default_rng(0)
    first = np.zeros((2, 2), dtype=np.float32)
    assert drop(first, rng, 1.0) is first
    first[:] = 99  # the caller reuses its buffer: the stored copy must not change
    for f in frames(5)[1:]:
        out = drop(f, rng, 1.0)
        np.testing.assert_array_equal(out, 0.0)
        out[:] = -1  # the returned repeat is a copy
    drop.reset()
    np.testing.assert_array_equal(drop(frames(8)[7], rng, 1.0), 7.0)


def test_frame_dropper_with_p0_never_repeats():
    drop, rng = FrameDropper(), np.random.default_rng(0)
    for i, f in enumerate(frames(20)):
        np.testing.assert_array_equal(drop(f, rng, 0.0), float(i))


def test_frame_dropper_drops_at_its_probability():
    drop, rng, n, p = FrameDropper(), np.random.default_rng(4), 4000, 0.3
    outs = [drop(f, rng, p)[0, 0] for f in frames(n)]
    dropped = sum(o != i for i, o in enumerate(outs))
    assert abs(dropped - (n - 1) * p) < 5 * math.sqrt(n * p * (1 - p))
    with pytest.raises(ValueError, match="drop_prob"):
        drop(frames(1)[0], rng, 1.5)


def test_the_envs_passenger_wins_over_the_randomisations_draw():
    """A matrix cell's passenger is that cell's: ``full`` draws a mass too, but the env's ``passenger_kg``
    is what sits on the seat and what ``info["perturbation"]`` reports; every other draw is unchanged."""
    import gymnasium as gym

    import flipper_rl

    def start(**kw):
        env = gym.make(flipper_rl.ENV_ID, robot="tracked-chair", randomization="full:heldout", **kw)
        _, info = env.reset(seed=11)
        chair = env.unwrapped.chair
        return info["perturbation"], float(env.unwrapped.model.body_mass[chair._params.passenger_id])

    drawn, drawn_mass = start()
    cell, cell_mass = start(passenger_kg=117.0)
    assert drawn.passenger_kg != 117.0 and drawn_mass == pytest.approx(drawn.passenger_kg)
    assert cell.passenger_kg == 117.0 and cell_mass == pytest.approx(117.0)
    assert dataclasses.replace(cell, passenger_kg=drawn.passenger_kg) == drawn
