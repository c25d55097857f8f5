"""A controller behind the tip-over guard in the simulated chair: the ``+guard`` names, what the guard
changes on ground the chair cannot climb, and that it changes nothing where it never takes over."""

from __future__ import annotations

import gymnasium as gym
import pytest

import flipper_rl
from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import run_episode, summarize
from flipper_rl.control.guarded import CARRY_GUARD, GuardedController, StepMeanImu, split_guard

CHAIR = {"robot": "tracked-chair-cushion", "passenger_kg": 120.0, "passenger_com_above_seat_m": 0.36,
         "actions": ["flippers", "seat", "speed"]}


def test_the_guard_suffix_names_the_controller_behind_the_carry_guard():
    assert split_guard("pretrained-carry+guard") == ("pretrained-carry", CARRY_GUARD)
    assert split_guard("runs/x/best.pt") == ("runs/x/best.pt", None)
    assert split_guard("+guard") == ("+guard", None)  # no controller before it: not a guarded name
    factory, needs = controller_factory("scripted+guard", flipper_rl.ENV_ID)
    assert needs == {} and isinstance(factory(0), GuardedController) and factory(0).config == CARRY_GUARD


@pytest.fixture(scope="module")
def steep_env():
    env = gym.make(flipper_rl.ENV_ID, terrain="beyond-steep-heldout", **CHAIR)
    yield env
    env.close()


def test_on_a_flight_too_steep_the_guard_backs_the_chair_off_and_stops(steep_env):
    plain_factory, _ = controller_factory("scripted", flipper_rl.ENV_ID)
    guarded_factory, _ = controller_factory("scripted+guard", flipper_rl.ENV_ID)
    plain = run_episode(steep_env, plain_factory(3), 3)
    guarded = run_episode(steep_env, guarded_factory(3), 3)
    assert plain.flipped and plain.guard_steps is None
    assert not guarded.flipped and not guarded.success and guarded.guard_steps > 0
    assert guarded.climbed_fraction < plain.climbed_fraction  # backed off, not stuck where it tipped
    summary = summarize([guarded])
    assert summary["guard_rate"] == 1.0 and "guard_rate" not in summarize([plain])


def test_where_the_guard_never_takes_over_the_episode_is_the_same():
    env = gym.make(flipper_rl.ENV_ID, terrain="standard", **{**CHAIR, "passenger_kg": 60.0,
                                                             "passenger_com_above_seat_m": 0.22})
    try:
        plain_factory, _ = controller_factory("scripted", flipper_rl.ENV_ID)
        plain = run_episode(env, plain_factory(1), 1)
        guarded = run_episode(env, GuardedController(plain_factory(1), CARRY_GUARD), 1)
    finally:
        env.close()
    assert plain.success and guarded.guard_steps == 0
    assert guarded.episode_return == plain.episode_return and guarded.steps == plain.steps


def test_under_full_randomisation_with_the_speed_lever_an_unguarded_episode_is_unchanged():
    """The episode's action delay applies to the belt lever: a guard that never takes over must not set the
    belts ahead of it (nor draw from the episode's random stream)."""
    env = gym.make(flipper_rl.ENV_ID, terrain="heldout", randomization="full:heldout",
                   **{**CHAIR, "passenger_kg": 60.0, "passenger_com_above_seat_m": 0.22})
    try:
        factory, _ = controller_factory("scripted", flipper_rl.ENV_ID)
        for seed in (2, 5):
            plain = run_episode(env, factory(seed), seed)
            guarded = run_episode(env, GuardedController(factory(seed), CARRY_GUARD), seed)
            assert guarded.guard_steps == 0
            assert (guarded.episode_return, guarded.steps) == (plain.episode_return, plain.steps)
    finally:
        env.close()


def test_an_exported_model_behind_the_guard_runs_through_the_runtime(exported_levers):
    from flipper_rl.control.deployed import DeployedController

    _, model, _ = exported_levers
    factory, needs = controller_factory(f"{model}+guard", flipper_rl.ENV_ID)
    controller = factory(0)
    assert isinstance(controller, GuardedController) and isinstance(controller.inner, DeployedController)
    assert needs["robot"] == "tracked-chair-cushion"


def test_a_new_guard_per_episode_leaves_one_hook_on_the_env():
    """tip_guard.py wraps every episode's controller anew on one env: the hooks must not pile up."""
    env = gym.make(flipper_rl.ENV_ID, terrain="standard")
    try:
        factory, _ = controller_factory("scripted", flipper_rl.ENV_ID)
        for seed in range(3):
            run_episode(gym.wrappers.TimeLimit(env.unwrapped, 3), GuardedController(factory(seed), CARRY_GUARD), seed)
        hooks = [h for h in env.unwrapped.physics_hooks if isinstance(getattr(h, "__self__", None), StepMeanImu)]
        assert len(hooks) == 1
    finally:
        env.close()
