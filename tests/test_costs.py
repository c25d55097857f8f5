"""Safety costs: each term is 1 exactly where its rule is broken, and the env reports them every step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.sim.costs import COST_TERMS, SafetyCosts


@given(tilt_deg=st.floats(0, 180), seat_deg=st.floats(-90, 90), flipped=st.booleans())
def test_each_term_is_its_rule(tilt_deg, seat_deg, flipped):
    costs = SafetyCosts(tilt_limit_deg=45.0, seat_limit_deg=15.0)
    terms = costs.terms(flipped, np.radians(tilt_deg), np.radians(seat_deg))
    assert tuple(terms) == COST_TERMS
    assert terms["tip"] == float(flipped)
    assert terms["tilt"] == float(np.radians(tilt_deg) > np.radians(45.0))
    assert terms["seat"] == float(abs(np.radians(seat_deg)) > np.radians(15.0))


@pytest.mark.parametrize("bad", [{"tilt_limit_deg": 181}, {"seat_limit_deg": -1}, {"seat_limit_deg": np.nan}])
def test_thresholds_are_checked(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SafetyCosts(**bad)


def test_the_env_reports_costs_and_a_flip_costs_a_tip():
    env = gym.make(flipper_rl.ENV_ID, terrain="standard")
    _, info = env.reset(seed=0)
    assert info["cost"] == 0.0 and all(info[f"cost_{t}"] == 0.0 for t in COST_TERMS)
    seat_steps = 0
    for _ in range(150):  # front tips down, rear tips up: measured to tip b-free over on this seed
        _, _, terminated, truncated, info = env.step(np.array([-1.0, 1.0]))
        assert info["cost"] == sum(info[f"cost_{t}"] for t in COST_TERMS)
        assert info["cost_tip"] == float(info["flipped"])
        seat_steps += info["cost_seat"]
        if terminated or truncated:
            break
    assert info["flipped"] and info["cost_tip"] == 1.0 and info["cost_tilt"] == 1.0
    # b-free's seat is fixed: propped up on its flippers the passenger leans with the chassis, past 15 deg
    assert seat_steps > 0


def test_a_levelled_seat_on_flat_ground_costs_nothing():
    env = gym.make(flipper_rl.ENV_ID, terrain="standard", robot="tracked-chair")
    env.reset(seed=0)
    for _ in range(4):  # the approach: flat floor, flippers level
        _, _, _, _, info = env.step(np.zeros(2))
        assert info["cost"] == 0.0
