"""Stair generator: geometry, presets, the random distribution, and bad parameters."""

import math

import numpy as np
import pytest

from flipper_rl.terrain import PRESETS, StairDistribution, StairSpec, stairs_mjcf


def test_standard_preset_is_the_papers_scene():
    s = PRESETS["standard"]
    assert (s.num_steps, s.rise_m, s.tread_m) == (6, 0.17, 0.29)
    assert s.height_m == pytest.approx(1.02)
    assert s.goal_x > s.top_edge_x > s.first_riser_x


def test_floor_height_profile():
    s = StairSpec()
    assert s.floor_height(0.0) == 0.0
    assert s.floor_height(s.first_riser_x + 0.01) == pytest.approx(s.rise_m)
    assert s.floor_height(s.first_riser_x + 2.5 * s.tread_m) == pytest.approx(3 * s.rise_m)
    assert s.floor_height(s.goal_x) == pytest.approx(s.height_m)


def test_mjcf_has_one_column_per_step():
    xml = stairs_mjcf(StairSpec(num_steps=4))
    assert xml.count('name="step_') == 4 and 'name="landing"' in xml and 'name="goal"' in xml


@pytest.mark.parametrize(
    "field, value",
    [("rise_m", -0.1), ("num_steps", 0), ("rise_m", float("nan")), ("friction", -1.0),
     ("tread_m", float("inf")), ("num_steps", 2.5), ("width_m", 0.5), ("friction", "high")],
)
def test_bad_parameters_name_the_field_and_range(field, value):
    with pytest.raises(ValueError, match=field):
        StairSpec(**{field: value})


def test_too_steep_flight_is_refused():
    with pytest.raises(ValueError, match="deg"):
        StairSpec(rise_m=0.25, tread_m=0.2)


def test_distribution_is_seeded_and_in_range():
    d = StairDistribution()
    a = [d.sample(np.random.default_rng(7)) for _ in range(1)]
    b = [d.sample(np.random.default_rng(7)) for _ in range(1)]
    assert a == b
    rng = np.random.default_rng(1)
    for _ in range(200):
        s = d.sample(rng)
        assert 0.12 <= s.rise_m <= 0.20 and 0.25 <= s.tread_m <= 0.35 and 3 <= s.num_steps <= 10
        ratio = s.friction / math.tan(math.atan2(s.rise_m, s.tread_m))
        assert 1.08 <= ratio <= 1.30


def test_train_and_heldout_splits_are_disjoint_and_standard_is_in_train():
    train, held = StairDistribution(split="train"), StairDistribution(split="heldout")
    rng = np.random.default_rng(0)
    for _ in range(100):
        s = held.sample(rng)
        ratio = s.friction * s.tread_m / s.rise_m
        assert train.cell_parity(s.rise_m, s.tread_m, ratio) == 0
        s = train.sample(rng)
        ratio = s.friction * s.tread_m / s.rise_m
        assert train.cell_parity(s.rise_m, s.tread_m, ratio) == 1
    std = PRESETS["standard"]
    assert train.cell_parity(std.rise_m, std.tread_m, std.friction * std.tread_m / std.rise_m) == 1
    with pytest.raises(ValueError, match="split"):
        StairDistribution(split="test")
