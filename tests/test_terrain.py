"""Stair generator: geometry, presets, the random distribution, and bad parameters."""

import math
import xml.etree.ElementTree as ET

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import flipper_rl
from flipper_rl.sim.scene import build_model
from flipper_rl.sim.terrain.stairs import PRESETS, StairDistribution, StairSpec, stairs_mjcf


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
     ("tread_m", float("inf")), ("num_steps", 2.5), ("width_m", 0.5), ("friction", "high"),
     # every upper limit too (rise 0.26 on a 0.6 m tread is only 23 deg: the limit, not the slope, refuses it)
     ("num_steps", 21), ("tread_m", 0.61), ("width_m", 4.01), ("approach_m", 5.01), ("landing_m", 5.01),
     ("friction", 2.01)],
)
def test_bad_parameters_name_the_field_and_range(field, value):
    with pytest.raises(ValueError, match=field):
        StairSpec(**{field: value})


def test_rise_and_goal_distance_upper_limits():
    with pytest.raises(ValueError, match="rise_m"):
        StairSpec(rise_m=0.26, tread_m=0.6)
    with pytest.raises(ValueError, match="goal_distance_m"):
        StairSpec(goal_distance_m=4.51, landing_m=5.0)


# The largest rise on a 0.15 m tread within the 59 deg limit: no float rise gives exactly 59.0 there, so the
# limit is tested as the step between this rise and the next float.
RISE_AT_LIMIT, TREAD_AT_LIMIT = 0.24964192235257765, 0.15


def test_slope_limit_lies_where_its_message_says():
    assert math.degrees(math.atan2(RISE_AT_LIMIT, TREAD_AT_LIMIT)) <= 59.0
    assert StairSpec(rise_m=RISE_AT_LIMIT, tread_m=TREAD_AT_LIMIT).slope_deg == pytest.approx(59.0)
    with pytest.raises(ValueError, match=r"59.0 deg flight; allowed slope is at most 59.0 deg"):
        StairSpec(rise_m=math.nextafter(RISE_AT_LIMIT, 1.0), tread_m=TREAD_AT_LIMIT)
    grip = (1.08, 1.2)  # 1.3 x tan(59 deg) would be past the friction limit
    StairDistribution(rise_m=(0.12, RISE_AT_LIMIT), tread_m=(TREAD_AT_LIMIT, 0.35), friction_ratio=grip)
    with pytest.raises(ValueError, match=r"can draw a 59.0 deg flight; allowed: at most 59.0 deg \(rise_m\[1\] "
                                         r"/ tread_m\[0\] <= 1.664\)"):
        StairDistribution(rise_m=(0.12, math.nextafter(RISE_AT_LIMIT, 1.0)), tread_m=(TREAD_AT_LIMIT, 0.35),
                          friction_ratio=grip)


def test_goal_must_lie_on_the_landing_at_least_20_cm_from_its_end():
    assert StairSpec(landing_m=1.5, goal_distance_m=1.5 - 0.2).goal_distance_m == 1.5 - 0.2  # at most: inclusive
    with pytest.raises(ValueError, match=r"goal_distance_m=1.3\d* must be at most landing_m - 0.2 = 1.30 so the goal"):
        StairSpec(landing_m=1.5, goal_distance_m=math.nextafter(1.5 - 0.2, 2.0))


def test_to_dict_rebuilds_the_same_flight():
    spec = StairSpec(num_steps=4, rise_m=0.15, tread_m=0.31, friction=0.9)
    assert spec.to_dict() == {"num_steps": 4, "rise_m": 0.15, "tread_m": 0.31, "width_m": 1.6, "approach_m": 0.6,
                              "landing_m": 1.5, "goal_distance_m": 0.6, "friction": 0.9}
    assert StairSpec(**spec.to_dict()) == spec


def test_floor_height_steps_up_at_each_riser_and_stays_on_the_landing():
    s = StairSpec(num_steps=4, rise_m=0.15, tread_m=0.31)
    for i in range(4):
        riser = s.first_riser_x + i * s.tread_m
        assert s.floor_height(riser - 1e-6) == pytest.approx(i * s.rise_m)
        assert s.floor_height(riser + 1e-6) == pytest.approx((i + 1) * s.rise_m)
        assert s.floor_height(riser + 0.5 * s.tread_m) == pytest.approx((i + 1) * s.rise_m)
    assert s.floor_height(s.top_edge_x + 0.01) == s.floor_height(s.goal_x + 1.0) == pytest.approx(s.height_m)


# A flight where every dimension differs from the defaults (and from each other).
ODD_FLIGHT = StairSpec(num_steps=4, rise_m=0.15, tread_m=0.31, width_m=1.3, approach_m=0.9, landing_m=1.7,
                       goal_distance_m=0.8, friction=0.9)


def _extent(model, name: str, axis: int) -> tuple[float, float]:
    """(low, high) of an axis-aligned box geom along ``axis`` (the compiled model's pos +- size)."""
    g = model.geom(name)
    np.testing.assert_allclose(g.quat, [1, 0, 0, 0])
    return (g.pos[axis] - g.size[axis], g.pos[axis] + g.size[axis])


def test_mjcf_geometry_matches_the_spec():
    """Each step: a riser strip, the rounded nosing and the tread box, together a solid from the floor."""
    s, r = ODD_FLIGHT, 0.01
    model = build_model(s)
    half_w = s.width_m / 2
    close = dict(abs=2e-5)  # the MJCF is written with 5 decimals
    material = {model.material(m).id: m for m in ("stair_a", "stair_b")}
    for i in range(1, s.num_steps + 1):
        x0, h = s.first_riser_x + (i - 1) * s.tread_m, i * s.rise_m
        assert _extent(model, f"step_{i}", 0) == pytest.approx((x0 + r, x0 + s.tread_m), **close)
        assert _extent(model, f"step_{i}", 2) == pytest.approx((0.0, h), **close)
        assert _extent(model, f"riser_{i}", 0) == pytest.approx((x0, x0 + r), **close)
        assert _extent(model, f"riser_{i}", 2) == pytest.approx((0.0, h - r), **close)
        for name in (f"step_{i}", f"riser_{i}"):
            assert _extent(model, name, 1) == pytest.approx((-half_w, half_w), **close)
        nosing = model.geom(f"nosing_{i}")
        assert nosing.pos == pytest.approx((x0 + r, 0.0, h - r), **close)
        assert nosing.size[:2] == pytest.approx((r, half_w), **close)  # radius, half-length along y
        assert abs(abs(nosing.quat[0]) - np.sqrt(0.5)) < 1e-6 and abs(abs(nosing.quat[1]) - np.sqrt(0.5)) < 1e-6
        for name in (f"step_{i}", f"riser_{i}", f"nosing_{i}"):
            assert material[int(model.geom(name).matid[0])] == ("stair_a" if i % 2 else "stair_b")
    assert _extent(model, "landing", 0) == pytest.approx((s.top_edge_x, s.top_edge_x + s.landing_m), **close)
    assert _extent(model, "landing", 1) == pytest.approx((-half_w, half_w), **close)
    assert _extent(model, "landing", 2) == pytest.approx((0.0, s.height_m), **close)
    goal = model.site("goal")
    assert goal.pos == pytest.approx((s.goal_x, 0.0, s.height_m + 0.005), **close)
    assert goal.size == pytest.approx((0.02, half_w, 0.005), **close)
    terrain = [model.geom(i) for i in range(model.ngeom) if model.geom(i).name.split("_")[0]
               in ("floor", "step", "riser", "nosing", "landing")]
    assert len(terrain) == 2 + 3 * s.num_steps
    for g in terrain:
        assert g.friction == pytest.approx((0.9, 0.005, 0.0001))


def test_mjcf_fragment_is_elements_only():
    root = ET.fromstring(f"<worldbody>{stairs_mjcf(ODD_FLIGHT)}</worldbody>")
    assert not (root.text or "").strip() and all(not (e.tail or "").strip() for e in root)
    assert [e.get("name") for e in root][:4] == ["floor", "step_1", "riser_1", "nosing_1"]


def test_downward_rays_see_the_floor_height_profile():
    """The compiled terrain and ``StairSpec.floor_height`` agree away from the rounded edges."""
    s = ODD_FLIGHT
    model = build_model(s)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # geom poses for the ray tests
    terrain_groups = np.array([1, 0, 1, 0, 0, 0], np.uint8)  # 0: solids, 2: rounding; not the robot
    geomid = np.zeros(1, np.int32)
    xs = np.linspace(s.first_riser_x - 0.3, s.top_edge_x + s.landing_m - 0.05, 400)
    checked = 0
    for x in xs:
        along = (x - s.first_riser_x) % s.tread_m
        if x > s.first_riser_x - 0.02 and x < s.top_edge_x + 0.02 and min(along, s.tread_m - along) < 0.02:
            continue  # within 2 cm of a riser: the nosing rounds the edge
        dist = mujoco.mj_ray(model, data, np.array([x, 0.3, 3.0]), np.array([0.0, 0.0, -1.0]), terrain_groups,
                             1, -1, geomid)
        assert 3.0 - dist == pytest.approx(s.floor_height(x), abs=2e-5), x
        checked += 1
    assert checked > 300


def test_too_steep_flight_is_refused():
    StairSpec(rise_m=0.25, tread_m=0.2)  # 51 deg: a flight too steep for the chair, still ground
    with pytest.raises(ValueError, match="deg"):
        StairSpec(rise_m=0.25, tread_m=0.15)


def test_distribution_refusals_name_the_pair_and_the_rule():
    with pytest.raises(ValueError, match=r"rise_m=\(0.15, 0.15\); allowed: \(low, high\) with low < high"):
        StairDistribution(rise_m=(0.15, 0.15))
    with pytest.raises(ValueError, match=r"num_steps=\(5, 4\); allowed: \(low, high\) with low <= high"):
        StairDistribution(num_steps=(5, 4))
    assert {StairDistribution(num_steps=(4, 4)).sample(np.random.default_rng(s)).num_steps for s in range(5)} == {4}
    with pytest.raises(ValueError, match=r"split='test'; allowed"):
        StairDistribution(split="test")
    for ratio, drawn in (((0.1, 0.2), "0.0343 to 0.16"), ((1.0, 11.0), "0.343 to 8.8")):
        with pytest.raises(ValueError, match=rf"draws friction {drawn}; allowed: friction within \[0.05, 2.0\]"):
            StairDistribution(friction_ratio=ratio)


def test_distribution_range_fields_are_bounded_by_the_spec_limits():
    for field, value in (("rise_m", (0.01, 0.2)), ("tread_m", (0.25, 0.7)), ("num_steps", (0, 5)),
                         ("num_steps", (3, 21)), ("rise_m", (0.12,)), ("tread_m", (0.2, 0.3, 0.4))):
        with pytest.raises(ValueError, match=field):
            StairDistribution(**{field: value})


def test_friction_limits_are_inclusive():
    """Ranges whose extreme draws give friction exactly 0.05 and exactly 2.0 (powers of two keep them exact)."""
    d = StairDistribution(rise_m=(0.0625, 0.125), tread_m=(0.25, 0.5), friction_ratio=(0.4, 4.0))
    assert 0.4 * 0.0625 / 0.5 == 0.05 and 4.0 * 0.125 / 0.25 == 2.0
    rng = np.random.default_rng(0)
    assert all(0.05 <= d.sample(rng).friction <= 2.0 for _ in range(20))


def test_every_step_count_of_the_range_is_drawn():
    rng, d = np.random.default_rng(4), StairDistribution()
    assert {d.sample(rng).num_steps for _ in range(300)} == set(range(3, 11))


def test_top_edge_of_a_range_belongs_to_the_last_cell():
    d = StairDistribution()
    for rise, tread, ratio in ((0.20, 0.30, 1.1), (0.13, 0.35, 1.1), (0.13, 0.30, 1.30), (0.20, 0.35, 1.30)):
        below = [math.nextafter(v, 0.0) if v in (0.20, 0.35, 1.30) else v for v in (rise, tread, ratio)]
        assert d.cell_parity(rise, tread, ratio) == d.cell_parity(*below)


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
