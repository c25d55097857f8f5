"""Ground beyond the chair on purpose (flights too slippery, flights too steep, steps too high): seeded draws,
their splits, why each is beyond the chair, the env drawing them, the ``carry-beyond`` matrix and how an
episode that stops short is counted."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.control.evaluation import run_episode
from flipper_rl.control.reference import ScriptedController
from flipper_rl.experiments.robustness_cells import CARRY_KWARGS, MATRICES
from flipper_rl.experiments.robustness_report import aggregate, markdown, wilson_interval
from flipper_rl.sim.terrain.beyond import high_step, random_high_step, random_slippery_flight, random_steep_flight
from flipper_rl.sim.terrain.catalogue import CURB_FRICTION, TERRAINS, env_id_for
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.stairs import StairDistribution, StairSpec

# The documented ranges, re-derived here (not through the module's constants): each axis is cut into 4
# equal cells, and a split is one colour of the checkerboard (train: odd sums of the cell indices).
SLIPPERY_GRID = {"rise_m": (0.12, 0.20), "tread_m": (0.25, 0.35), "friction_ratio": (0.5, 0.95)}
STEEP_GRID = {"rise_m": (0.22, 0.24), "tread_m": (0.15, 0.17), "friction_ratio": (1.08, 1.20)}
HIGH_STEP_GRID = {"height_m": (0.45, 0.49), "friction": (0.55, 0.95)}

# What the chair was measured to climb (src/flipper_rl/sim/terrain/beyond.py): a flight at 1.05 x tan(slope)
# and one of 50 deg with 80 kg (scripted), a 0.41 m step (the camera controller; the scripted one 0.28 m).
CLIMBED_RATIO, CLIMBED_STEEPEST_DEG, MOUNTED_HIGHEST_M = 1.05, 50.0, 0.41


def _cells(values: tuple[float, ...], grid: dict) -> tuple[int, ...]:
    out = []
    for value, (lo, hi) in zip(values, grid.values(), strict=True):
        assert lo - 1e-9 <= value <= hi + 1e-9, (value, lo, hi)  # a ratio recomputed from friction rounds
        edges = np.linspace(lo, hi, 5)
        out.append(min(max(int(np.searchsorted(edges, value, side="right")) - 1, 0), 3))
    return tuple(out)


def _flight_cell(grid: dict):
    def cell(s: StairSpec) -> tuple[int, ...]:
        assert isinstance(s, StairSpec) and 3 <= s.num_steps <= 10
        return _cells((s.rise_m, s.tread_m, s.friction * s.tread_m / s.rise_m), grid)
    return cell


def _step_cell(s: CourseSpec) -> tuple[int, ...]:
    (step,) = s.features()
    assert step.up and step.num_steps == 1 and s.kind == "curb"
    return _cells((step.rise_m, s.friction), HIGH_STEP_GRID)


DRAWS = {"slippery": (random_slippery_flight, _flight_cell(SLIPPERY_GRID)),
         "steep": (random_steep_flight, _flight_cell(STEEP_GRID)), "high-step": (random_high_step, _step_cell)}


def _beyond_by_construction(kind: str, spec) -> None:
    """Why ``spec`` is beyond the chair: the rule its kind is built on, against what the chair was seen to climb."""
    if kind == "high-step":
        assert spec.features()[0].rise_m > MOUNTED_HIGHEST_M
        return
    tan = spec.rise_m / spec.tread_m
    if kind == "slippery":  # under tan(slope) no track climbs the nosings it lies on
        assert spec.friction < tan and spec.friction / tan < CLIMBED_RATIO
    else:  # too steep, with the grip of a climbable flight: it is not the friction that stops it
        assert spec.slope_deg > CLIMBED_STEEPEST_DEG and spec.friction / tan >= CLIMBED_RATIO


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(sorted(DRAWS)),
       split=st.sampled_from(["all", "train", "heldout"]))
def test_every_draw_is_seeded_in_range_of_its_split_and_beyond_the_chair(seed, kind, split):
    draw, cell = DRAWS[kind]
    a, b = draw(np.random.default_rng(seed), split), draw(np.random.default_rng(seed), split)
    assert a == b
    parity = sum(cell(a)) % 2  # _cells asserts every value within its documented range
    if split != "all":
        assert parity == (1 if split == "train" else 0)
    _beyond_by_construction(kind, a)


@pytest.mark.parametrize("kind", sorted(DRAWS))
def test_train_and_heldout_are_complementary_halves_and_all_draws_from_both(kind):
    draw, cell = DRAWS[kind]
    rng = np.random.default_rng(0)
    n_cells = 4 ** (2 if kind == "high-step" else 3)
    cells = {split: {cell(draw(rng, split)) for _ in range(40 * n_cells // 2)} for split in ("train", "heldout")}
    assert not cells["train"] & cells["heldout"]
    assert len(cells["train"]) == len(cells["heldout"]) == n_cells // 2  # each half covered
    assert {sum(c) % 2 for c in cells["train"]} == {1} and {sum(c) % 2 for c in cells["heldout"]} == {0}
    assert {sum(cell(draw(rng, "all"))) % 2 for _ in range(200)} == {0, 1}
    with pytest.raises(ValueError, match="split='test'; allowed"):
        draw(rng, "test")


def test_the_catalogue_names_each_kind_with_its_three_splits_and_says_it_is_beyond_on_purpose():
    for prefix, kind, env_id in (("beyond-slippery-", "stairs-up", flipper_rl.ENV_ID),
                                 ("beyond-steep-", "stairs-up", flipper_rl.ENV_ID),
                                 ("beyond-high-step-", "curb", flipper_rl.TERRAIN_ENV_ID)):
        names = [n for n in TERRAINS if n.startswith(prefix)]
        assert names == [f"{prefix}{split}" for split in ("random", "train", "heldout")]
        for name in names:
            entry = TERRAINS[name]
            assert entry.kind == kind and entry.random and env_id_for(name) == env_id
            assert "beyond the chair on purpose" in entry.description
    assert CURB_FRICTION == HIGH_STEP_GRID["friction"]  # the high steps take the random curbs' friction


@pytest.mark.parametrize("name, kind", [("beyond-slippery-heldout", "slippery"), ("beyond-steep-train", "steep"),
                                        ("beyond-high-step-heldout", "high-step")])
def test_the_env_draws_the_named_ground_per_seed_and_refuses_a_distribution(name, kind):
    # a flight up beyond the chair must come from its own draw, not from the ascent's distribution
    env = gym.make(env_id_for(name), terrain=name)
    specs = []
    for seed in (0, 1, 0):
        _, info = env.reset(seed=seed)
        specs.append(env.unwrapped.stairs)
        _beyond_by_construction(kind, specs[-1])
    env.close()
    assert specs[0] == specs[2] != specs[1]
    with pytest.raises(ValueError, match="distribution applies to the random flights up"):
        gym.make(flipper_rl.ENV_ID, terrain=name, distribution=StairDistribution())


def test_a_step_past_the_curb_limit_or_a_bad_friction_is_refused_by_name():
    assert high_step(0.49, 0.6).height_m == pytest.approx(0.49)
    with pytest.raises(ValueError, match=r"height_m=0\.5"):
        high_step(0.5, 0.6)
    with pytest.raises(ValueError, match="friction"):
        high_step(0.4, 0.0)


@pytest.mark.parametrize("name", ["beyond-slippery-heldout", "beyond-steep-heldout", "beyond-high-step-heldout"])
def test_the_scripted_controller_does_not_cross_a_drawn_terrain_of_each_kind(name):
    """One episode each with the lighter passenger (the one that climbs the most), as the matrix runs it."""
    env = gym.make(env_id_for(name), terrain=name, robot="tracked-chair-cushion", passenger_kg=80.0,
                   passenger_com_above_seat_m=0.25, **CARRY_KWARGS)
    result = run_episode(env, ScriptedController(), seed=3)
    env.close()
    assert result.success is False and not result.physics_failure


def test_the_carry_beyond_matrix_is_the_three_heldout_halves_times_two_passengers_on_the_carry_chair():
    cells = MATRICES["carry-beyond"]
    assert sorted((c.terrain, c.env_kwargs["passenger_kg"], c.env_kwargs["passenger_com_above_seat_m"])
                  for c in cells) == sorted((f"beyond-{k}-heldout", kg, com) for k in ("slippery", "steep", "high-step")
                                            for kg, com in ((80.0, 0.25), (120.0, 0.36)))
    carry = {c.env_kwargs["passenger_kg"]: c.env_kwargs for c in MATRICES["carry"]}
    for c in cells:  # the carry matrix's chair, levers and passengers, on other ground
        assert c.env_kwargs == carry[c.env_kwargs["passenger_kg"]]
        assert c.env_kwargs["robot"] == "tracked-chair-cushion" and c.env_kwargs["actions"] == CARRY_KWARGS["actions"]
    assert len({c.name for c in cells}) == 6


def _row(seed, success, flipped, failure=False, climbed=0.3, direction=None):
    return {"seed": seed, "success": success, "flipped": flipped, "episode_return": 0.0, "steps": 150,
            "physics_failure": failure, "climbed_fraction": climbed, "flip_direction": direction}


def test_a_timed_out_episode_counts_as_a_stop_and_the_table_shows_stops_and_the_flip_interval():
    rows = [_row(0, False, False, climbed=0.1), _row(1, False, False, climbed=0.3),
            _row(2, False, True, climbed=0.25, direction="back"), _row(3, False, False, failure=True),
            _row(4, True, False, climbed=1.0)]
    agg = aggregate(rows)
    assert (agg["successes"], agg["flips"], agg["stops"], agg["physics_failures"]) == (1, 1, 2, 1)
    assert agg["stop_ci95"] == pytest.approx(list(wilson_interval(2, 5)))
    assert agg["mean_stop_climbed_fraction"] == pytest.approx(0.2)
    assert agg["mean_flip_climbed_fraction"] == pytest.approx(0.25) and agg["flip_directions"] == {"back": 1}
    report = {"spec": {"episodes": 5, "seed": 0, "controllers": ["c"], "matrix": [{"name": "x", "label": "x"}]},
              "results": [{"controller": "c", "cell": "x", **agg}]}
    lo, hi = agg["flip_ci95"]
    assert f"· 1 flip [{100 * lo:.1f}-{100 * hi:.1f} %] · **1 physics failure** · 2 stopped ·" in markdown(report)
    # an env that reports neither success nor flips has no stops either (not zero of them)
    silent = {"seed": 0, "success": None, "flipped": None, "episode_return": 0.0, "steps": 1}
    assert aggregate([silent])["stops"] is None
