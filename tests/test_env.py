"""FlipperStairs-v0 as a Gymnasium environment."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import flipper_rl
from flipper_rl.sim.rewards import TERMS
from flipper_rl.sim.terrain.stairs import StairSpec


@pytest.fixture()
def env():
    e = gym.make(flipper_rl.ENV_ID)
    yield e
    e.close()


def test_check_env_passes_without_warnings():
    env = gym.make(flipper_rl.ENV_ID).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


def test_spaces_and_observation(env):
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["front_depth"].shape == (4, 34, 34) and obs["imu"].shape == (6,)
    assert np.array_equal(obs["front_depth"][0], obs["front_depth"][3]), "reset fills the stack"
    assert env.action_space.shape == (2,)
    assert env.spec.max_episode_steps == 150
    obs2, *_ = env.step(np.zeros(2, np.float32))
    assert np.array_equal(obs2["front_depth"][:3], obs["front_depth"][1:]), "frames shift oldest-first"
    assert obs["imu"][5] == pytest.approx(9.81, abs=0.5), "level accelerometer reads +g on z"


def test_proprioception_option():
    env = gym.make(flipper_rl.ENV_ID, proprioception=True)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.array([0.5, -0.5], np.float32))
    assert obs["proprio"].shape == (4,)
    assert np.allclose(obs["proprio"][2:], [0.5, -0.5])
    assert obs["proprio"][0] > 0.05, "front flippers moved toward the raised target"


def _rollout(env, seed, n=30):
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append((r, info["x_m"], obs["imu"].copy(), obs["front_depth"][-1].copy()))
        if term:
            break
    return out


def test_same_seed_same_episode(env):
    a, b = _rollout(env, 5), _rollout(env, 5)
    assert len(a) == len(b)
    for (ra, xa, ia, da), (rb, xb, ib, db) in zip(a, b, strict=True):
        assert ra == rb and xa == xb and np.array_equal(ia, ib) and np.array_equal(da, db)
    c = _rollout(env, 6)
    assert [x for _, x, _, _ in a] != [x for _, x, _, _ in c]


def test_reward_terms_sum_to_reward(env):
    env.reset(seed=1)
    for _ in range(40):
        _, reward, term, _, info = env.step(env.action_space.sample())
        assert sum(info[f"reward_{t}"] for t in TERMS) == pytest.approx(reward)
        if term:
            break
    assert info["reward_gyro"] <= 0 and info["reward_inclination"] <= 0


def test_progress_and_stuck_terms(env):
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert info["reward_progress"] > 0 and info["reward_stuck"] == 0, "driving on the approach is progress"
    stuck = gym.make(flipper_rl.ENV_ID, belt_speed_mps=0.0)
    stuck.reset(seed=0)
    _, _, _, _, info = stuck.step(np.zeros(2, np.float32))
    assert info["reward_stuck"] == -5.0 and info["reward_progress"] == 0


def test_flip_detection(env):
    env.reset(seed=0)
    base = env.unwrapped
    # Upside down: a half turn about the x axis.
    base.data.qpos[3:7] = [0.0, 1.0, 0.0, 0.0]
    base.data.qpos[2] = 0.4
    _, reward, term, trunc, info = env.step(np.zeros(2, np.float32))
    assert term and not trunc and info["flipped"]
    assert reward == -1000.0 and info["reward_flip"] == -1000.0


def test_goal_detection(env):
    env.reset(seed=0)
    base = env.unwrapped
    stairs = base.stairs
    base.data.qpos[0] = stairs.goal_x + 0.05
    base.data.qpos[2] = stairs.height_m + 0.11
    _, reward, term, _, info = env.step(np.zeros(2, np.float32))
    assert term and info["goal_reached"] and reward == 100.0


def test_truncation_not_termination():
    env = gym.make(flipper_rl.ENV_ID, belt_speed_mps=0.0)
    env.reset(seed=0)
    for _ in range(150):
        _, _, term, trunc, _ = env.step(np.zeros(2, np.float32))
        assert not term
    assert trunc


@pytest.mark.parametrize("bad", [np.array([np.nan, 0.0]), np.zeros(3), np.array([np.inf, 0.0]), [[0.0, 0.0]]])
def test_bad_actions_raise(env, bad):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)


def test_out_of_range_action_is_clipped(env):
    env.reset(seed=0)
    env.step(np.array([5.0, -5.0]))
    assert np.allclose(env.unwrapped.data.ctrl, [np.pi / 2, -np.pi / 2])


@pytest.mark.filterwarnings("ignore:.*render_mode.*:UserWarning")
@pytest.mark.parametrize("kwargs, name", [
    ({"terrain": "moon"}, "terrain"), ({"physics_dt_s": 0.003}, "physics_dt_s"),
    ({"belt_speed_mps": -1.0}, "belt_speed_mps"), ({"gyro_weight": (1.0, -1.0, 1.0)}, "gyro_weight"),
    ({"render_mode": "hologram"}, "render_mode"),
])
def test_bad_config_raises(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make(flipper_rl.ENV_ID, **kwargs)


def test_stairs_option_and_random_terrain():
    env = gym.make(flipper_rl.ENV_ID, terrain="random")
    _, info = env.reset(seed=3)
    first = info["stairs"]
    _, info = env.reset(seed=3)
    assert info["stairs"] == first
    _, info = env.reset(seed=4)
    assert info["stairs"] != first
    _, info = env.reset(seed=0, options={"stairs": StairSpec(num_steps=3)})
    assert info["stairs"].num_steps == 3


def test_render_modes():
    env = gym.make(flipper_rl.ENV_ID, render_mode="depth_array")
    env.reset(seed=0)
    depth = env.render()
    assert depth.shape == (34, 68) and depth.dtype == np.float32 and depth.max() > 0.5
    rgb_env = gym.make(flipper_rl.ENV_ID, render_mode="rgb_array", render_width=160, render_height=120)
    rgb_env.reset(seed=0)
    try:
        img = rgb_env.render()
    except Exception as exc:  # pragma: no cover - depends on the machine's OpenGL
        pytest.skip(f"no OpenGL context: {exc}")
    assert img.shape == (120, 160, 3) and img.std() > 5


def test_other_physics_timesteps_work():
    env = gym.make(flipper_rl.ENV_ID, physics_dt_s=0.002)  # 125 physics steps: not a multiple of 4
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert info["progress_m"] > 0.02
    with pytest.raises(ValueError, match="imu_samples_per_step"):
        gym.make(flipper_rl.ENV_ID, imu_samples_per_step=0)
