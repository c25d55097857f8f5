"""The discrete increment/decrement flipper actions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flipper_rl.envs.discrete import HOLD, MOVES, DiscreteFlipperActions
from flipper_rl.envs.flipper import FlipperStairsEnv


def test_nine_moves_each_pair_down_hold_or_up():
    assert len(MOVES) == 9 and len(set(MOVES)) == 9 and MOVES[HOLD] == (0, 0)
    env = DiscreteFlipperActions(FlipperStairsEnv(), step_deg=15.0)
    assert env.action_space.n == 9
    env.reset(seed=0)
    _, _, _, _, info = env.step(MOVES.index((1, -1)))
    assert info["flipper_targets_deg"].tolist() == [15.0, -15.0]
    env.step(MOVES.index((1, 0)))
    env.step(HOLD)
    assert env.targets_deg.tolist() == [30.0, -15.0]
    # the servos follow: after a few more holds the measured angles approach the targets
    for _ in range(6):
        _, _, _, _, info = env.step(HOLD)
    assert np.degrees(info["flipper_angles_rad"]) == pytest.approx([30.0, -15.0], abs=3.0)
    env.reset(seed=1)
    assert env.targets_deg.tolist() == [0.0, 0.0]


@settings(max_examples=20, deadline=None)
@given(actions=st.lists(st.integers(0, 8), min_size=1, max_size=25), step=st.floats(0.5, 90.0))
def test_targets_are_the_clipped_sum_of_the_moves(actions, step):
    env = DiscreteFlipperActions(FlipperStairsEnv(physics_dt_s=0.01, control_dt_s=0.05), step_deg=step)
    env.reset(seed=0)
    expected = np.zeros(2)
    for a in actions:
        expected = np.clip(expected + step * np.array(MOVES[a]), -90.0, 90.0)
        _, _, terminated, truncated, info = env.step(a)
        assert info["flipper_targets_deg"] == pytest.approx(expected)
        if terminated or truncated:
            break


@pytest.mark.parametrize("step", [0.0, -5.0, 91.0, float("nan"), "10"])
def test_a_bad_step_is_refused_by_name(step):
    with pytest.raises(ValueError, match="step_deg"):
        DiscreteFlipperActions(FlipperStairsEnv(), step_deg=step)


@pytest.mark.parametrize("action", [9, -1, 2.5, np.array([0.1, 0.2])])
def test_a_bad_action_is_refused(action):
    env = DiscreteFlipperActions(FlipperStairsEnv())
    env.reset(seed=0)
    with pytest.raises(ValueError, match="allowed: a whole number 0-8"):
        env.step(action)
