"""A learned policy keeps the observation and action of the env id it was trained on, in any env: a
policy of ``flipper_rl/PassengerChair-v0`` (proprioception and every lever are that id's own keywords,
not its run's) runs in the stairs and terrain envs of a robustness matrix, on the cell's robot."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import flipper_rl
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import build_actor
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.policies.actor import Policy, action_bounds
from flipper_rl.agents.policies.load import controller_factory, load_controller
from flipper_rl.storage import save_checkpoint

TINY = NetConfig(hidden=(8,), conv_filters=(2,), vector_dim=4)


@pytest.fixture(scope="module")
def carry_policy(tmp_path_factory):
    env = gym.make(flipper_rl.PASSENGER_ENV_ID)
    spec = ObsSpec.from_space(env.observation_space)
    low, high = action_bounds(env.action_space)
    policy = Policy(build_actor(spec, len(low), TINY), spec, low, high, TINY, "dagger", flipper_rl.PASSENGER_ENV_ID,
                    env_kwargs={"terrain": "carry-train"})  # as a run stores them: the id's own keywords left out
    path = tmp_path_factory.mktemp("carry") / "policy.pt"
    save_checkpoint(path, {"kind": "policy", "policy": policy.to_payload()})
    env.close()
    return str(path)


def test_the_registered_ids_keywords_are_the_policys_observation_keywords(carry_policy):
    expected = {"proprioception": True, "actions": ["flippers", "seat", "speed"]}
    assert load_controller(carry_policy).env_kwargs == expected


@pytest.mark.parametrize("env_id", [flipper_rl.ENV_ID, flipper_rl.TERRAIN_ENV_ID])
def test_it_runs_in_the_other_envs_on_the_cells_robot(carry_policy, env_id):
    make, needs = controller_factory(carry_policy, env_id, robot="tracked-chair-cushion")
    env = gym.make(env_id, **needs, robot="tracked-chair-cushion")
    obs, _ = env.reset(seed=0)
    action = make(0).act(obs, env.unwrapped)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1.0)
    env.close()


def test_on_a_robot_without_its_seat_it_is_refused_by_name(carry_policy):
    with pytest.raises(ValueError, match=r"trained on robot 'tracked-chair-cushion'"):
        controller_factory(carry_policy, flipper_rl.ENV_ID, robot="b-free")
