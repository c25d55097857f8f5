"""Stair generator: geometry, presets, the random distribution, and bad parameters."""

import math

import gymnasium as gym
import numpy as np
import pytest

import flipper_rl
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


# The documented grid, re-derived here (not through StairDistribution.cell_parity): the
# StairDistribution docstring's default ranges, each cut into 4 equal cells; the two splits are
# the two colours of the 4 x 4 x 4 checkerboard, and the standard flight lies in a training cell.
GRID_RANGES = {"rise_m": (0.12, 0.20), "tread_m": (0.25, 0.35), "friction_ratio": (1.08, 1.30)}
CELLS_PER_AXIS = 4


def _cell(stairs: StairSpec) -> tuple[int, int, int]:
    """(rise, tread, friction ratio) grid cell of a flight, each index 0..3.

    The friction ratio is friction / tan(slope) = friction * tread / rise.
    """
    ratio = stairs.friction * stairs.tread_m / stairs.rise_m
    out = []
    for value, (lo, hi) in zip((stairs.rise_m, stairs.tread_m, ratio), GRID_RANGES.values(), strict=True):
        assert lo <= value <= hi
        edges = np.linspace(lo, hi, CELLS_PER_AXIS + 1)
        out.append(min(int(np.searchsorted(edges, value, side="right")) - 1, CELLS_PER_AXIS - 1))
    return tuple(out)


def _is_training_cell(cell: tuple[int, int, int]) -> bool:
    """Checkerboard colour of ``cell``: the colour of the standard flight's cell is "train"."""
    return sum(cell) % 2 == sum(_cell(PRESETS["standard"])) % 2


ALL_CELLS = {(i, j, k) for i in range(4) for j in range(4) for k in range(4)}


@pytest.fixture(scope="module")
def split_cells():
    """Cells hit by 1000 draws of each split: {"train": set, "heldout": set}."""
    rng = np.random.default_rng(0)
    out = {}
    for split in ("train", "heldout"):
        distribution = StairDistribution(split=split)
        out[split] = {_cell(distribution.sample(rng)) for _ in range(1000)}
    return out


def test_train_and_heldout_fill_complementary_checkerboard_halves(split_cells):
    train, held = split_cells["train"], split_cells["heldout"]
    assert not train & held, "no grid cell holds both training and held-out flights"
    # 1000 draws over 32 cells: each cell is missed with odds ~ exp(-31): both halves cover all.
    assert train | held == ALL_CELLS and len(train) == len(held) == 32
    assert all(_is_training_cell(c) for c in train) and not any(_is_training_cell(c) for c in held)
    # A checkerboard: each cell's face neighbours all belong to the other half.
    for cell in train:
        for axis in range(3):
            for step in (-1, 1):
                n = list(cell)
                n[axis] += step
                if tuple(n) in ALL_CELLS:
                    assert tuple(n) in held


def test_all_split_draws_from_both_halves_and_bad_split_is_refused():
    rng, distribution = np.random.default_rng(2), StairDistribution()
    cells = {_cell(distribution.sample(rng)) for _ in range(1500)}
    assert cells == ALL_CELLS
    with pytest.raises(ValueError, match="split"):
        StairDistribution(split="test")


@pytest.mark.parametrize("terrain", ["train", "heldout"])
def test_env_terrain_split_draws_from_its_half(terrain):
    env = gym.make(flipper_rl.ENV_ID, terrain=terrain)
    flights = [env.reset(seed=seed)[1]["stairs"] for seed in range(24)]
    assert len(set(flights)) == len(flights), "a new flight per seed"
    assert all(_is_training_cell(_cell(s)) == (terrain == "train") for s in flights)
    assert len({_cell(s) for s in flights}) >= 8  # spread over the half, not one cell


def test_env_standard_terrain_is_the_standard_flight():
    env = gym.make(flipper_rl.ENV_ID, terrain="standard")
    for seed in range(3):
        stairs = env.reset(seed=seed)[1]["stairs"]
        assert stairs == PRESETS["standard"] == StairSpec()
        assert (stairs.num_steps, stairs.rise_m, stairs.tread_m, stairs.friction) == (6, 0.17, 0.29, 0.65)
