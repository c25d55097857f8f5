"""Side slopes: the rolled slab against ray casts, the rolled start, the random kind's ranges and split halves."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_course import surface_by_ray  # the ray cast down to the terrain, shared

from flipper_rl.envs.flipper import FlipperStairsEnv
from flipper_rl.sim.privileged import PRIVILEGED_FIELDS
from flipper_rl.sim.scene import build_model
from flipper_rl.sim.terrain.side_slope import SideSlopeSpec, random_side_slope

# The documented ranges, re-derived here: 4 equal cells per axis, train = odd sums of the cell indices.
GRID = {"slope_deg": (5.0, 25.0), "run_m": (2.0, 4.0), "friction_ratio": (1.2, 2.0)}


def _cell(s: SideSlopeSpec) -> tuple[int, ...]:
    values = (s.slope_deg, s.run_m, s.friction / math.tan(math.radians(s.slope_deg)))
    out = []
    for value, (lo, hi) in zip(values, GRID.values(), strict=True):
        assert lo - 1e-9 <= value <= hi + 1e-9, (value, lo, hi)
        out.append(min(int(np.searchsorted(np.linspace(lo, hi, 5), value, side="right")) - 1, 3))
    return tuple(out)



@pytest.mark.parametrize("side", ["left", "right"])
def test_the_slab_is_the_plane_floor_height_describes(side):
    spec = SideSlopeSpec(slope_deg=20.0, side=side, width_m=3.0)
    model = build_model(spec)
    for x in (-1.0, 0.0, 1.5, spec.goal_x, spec.end_x - 0.1):
        for y in (-1.4, -0.5, 0.0, 0.7, 1.4):
            assert surface_by_ray(model, x, y) == pytest.approx(spec.floor_height(x, y), abs=1e-4), (x, y)
    high, low = (1.5, -1.5) if side == "left" else (-1.5, 1.5)
    assert spec.floor_height(1.0, low) == pytest.approx(0.0, abs=1e-12)  # the low edge meets the floor
    assert spec.floor_height(1.0, high) == pytest.approx(3.0 * math.tan(math.radians(20.0)))
    assert spec.floor_height(1.0, 1.6) == spec.floor_height(spec.end_x + 0.1, 0.0) == 0.0  # past the slab
    assert spec.goal_height_m == 0.0 and spec.start_height_m == pytest.approx(spec.floor_height(0.0))


@pytest.mark.parametrize("side, sign", [("left", 1.0), ("right", -1.0)])
def test_the_robot_starts_rolled_on_the_slope_and_the_privileged_state_reads_it(side, sign):
    spec = SideSlopeSpec(slope_deg=18.0, side=side)
    env = FlipperStairsEnv(terrain=spec, privileged=True)
    obs, _ = env.reset(seed=1)
    p = dict(zip(PRIVILEGED_FIELDS, obs["privileged"], strict=True))
    assert p["roll_rad"] == pytest.approx(sign * math.radians(18.0), abs=math.radians(1.0))
    assert abs(p["pitch_rad"]) < math.radians(2.0)
    # settled on the plane under it, not dropped onto it nor sunk into it (its height on level ground)
    level = FlipperStairsEnv(terrain="curb-up", privileged=True).reset(seed=1)[0]["privileged"]
    height = PRIVILEGED_FIELDS.index("height_above_floor_m")
    assert p["height_above_floor_m"] == pytest.approx(level[height], abs=0.01)
    assert p["rise_m"] == 0.0 and p["num_steps"] == 0 and p["to_goal_m"] == pytest.approx(
        spec.goal_x - env.robot.position[0], abs=1e-5)
    assert not any(w.number for w in env.data.warning)


def test_bad_fields_are_refused_by_name():
    for kwargs, field in ((dict(slope_deg=1.0), "slope_deg"), (dict(slope_deg=31.0), "slope_deg"),
                          (dict(side="up"), "side"), (dict(run_m=0.5), "run_m"), (dict(width_m=0.5), "width_m"),
                          (dict(friction=float("nan")), "friction"), (dict(slope_deg="steep"), "slope_deg")):
        with pytest.raises(ValueError, match=field) as err:
            SideSlopeSpec(**kwargs)
        assert "\n" not in str(err.value) and "allowed" in str(err.value)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), split=st.sampled_from(["all", "train", "heldout"]))
def test_every_draw_is_seeded_in_range_and_of_its_split(seed, split):
    a, b = random_side_slope(np.random.default_rng(seed), split), random_side_slope(np.random.default_rng(seed), split)
    assert a == b and a.kind == "side-slope" and a.side in ("left", "right")
    parity = sum(_cell(a)) % 2
    if split != "all":
        assert parity == (1 if split == "train" else 0)


def test_train_and_heldout_are_complementary_halves():
    rng = np.random.default_rng(0)
    cells = {split: {_cell(random_side_slope(rng, split)) for _ in range(1200)} for split in ("train", "heldout")}
    assert not cells["train"] & cells["heldout"] and len(cells["train"]) == len(cells["heldout"]) == 32
    assert {sum(_cell(random_side_slope(rng))) % 2 for _ in range(100)} == {0, 1}
    assert {random_side_slope(rng, "heldout").side for _ in range(40)} == {"left", "right"}
    with pytest.raises(ValueError, match="split"):
        random_side_slope(rng, "test")
