"""Reference controllers on the standard flight: the task needs flipper control and is solvable."""

import pytest

from flipper_rl.control.evaluation import evaluate
from flipper_rl.control.reference import make_controller


def test_scripted_controller_climbs_standard():
    summary, _ = evaluate(lambda s: make_controller("scripted", s), episodes=4, seed=0, progress=False)
    assert summary["success_rate"] == 1.0 and summary["flip_rate"] == 0.0
    assert summary["mean_climbed_fraction"] == 1.0


@pytest.mark.parametrize("name", ["flat", "paper-posture"])
def test_fixed_postures_do_not_climb_standard(name):
    summary, _ = evaluate(lambda s: make_controller(name, s), episodes=3, seed=0, progress=False)
    assert summary["success_rate"] == 0.0
    assert summary["mean_climbed_fraction"] < 0.5


def test_scripted_climbs_the_random_distribution():
    summary, _ = evaluate(lambda s: make_controller("scripted", s), episodes=4, seed=100,
                          env_kwargs={"terrain": "random"}, progress=False)
    assert summary["success_rate"] >= 0.75


def test_unknown_controller():
    with pytest.raises(ValueError, match="allowed"):
        make_controller("teleport")
