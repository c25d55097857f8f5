"""Test fixtures: a synthetic env with the flipper env's observation semantics.

``StackingDepthEnv`` is not physics: random depth frames (metres, some pixels 0
= no reading) stacked exactly as the flipper env stacks them (4 frames, oldest
first, one new frame per step, the first frame repeated at reset), an IMU-like
vector that is *not* a stack, and 150-step truncation. It exercises replay
storage, frame-stack reconstruction and the Dict-observation code paths.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

SYNTH_ID = "FlipperSynthetic-v0"


class StackingDepthEnv(gym.Env):
    """Random frames with 4-frame stacking; optional random terminations."""

    metadata: dict = {"render_modes": []}

    def __init__(self, episode_len: int = 150, size: int = 34, frames: int = 4,
                 terminate_prob: float = 0.0, proprio: bool = False, privileged: bool = False) -> None:
        from flipper_rl.validation import check_bool, check_number

        # validated like every env of the package, so config property tests can pass it anything
        episode_len = check_number("episode_len", episode_len, ge=1, le=10_000, integer=True)
        size = check_number("size", size, ge=8, le=64, integer=True)
        frames = check_number("frames", frames, ge=1, le=8, integer=True)
        terminate_prob = check_number("terminate_prob", terminate_prob, ge=0, le=1)
        proprio = check_bool("proprio", proprio)
        privileged = check_bool("privileged", privileged)
        self.episode_len, self.size, self.frames = episode_len, size, frames
        self.terminate_prob = terminate_prob
        depth = spaces.Box(0.0, 4.5, (frames, size, size), np.float32)
        obs = {"front_depth": depth, "back_depth": depth,
               "imu": spaces.Box(-50.0, 50.0, (6,), np.float32)}
        if proprio:
            obs["proprio"] = spaces.Box(-1.0, 1.0, (4,), np.float32)
        if privileged:  # stands in for the stairs env's simulator state (asymmetric critics)
            obs["privileged"] = spaces.Box(-10.0, 10.0, (5,), np.float32)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def _frame(self) -> np.ndarray:
        f = self.np_random.uniform(0.5, 4.5, (self.size, self.size)).astype(np.float32)
        f[self.np_random.random((self.size, self.size)) < 0.1] = 0.0  # "no reading"
        return f

    def _obs(self) -> dict:
        out = {k: np.stack(v) for k, v in self.stacks.items()}
        out["imu"] = self.np_random.normal(0, 3, 6).astype(np.float32)
        if "proprio" in self.observation_space.spaces:
            out["proprio"] = self.np_random.uniform(-1, 1, 4).astype(np.float32)
        if "privileged" in self.observation_space.spaces:
            out["privileged"] = np.full(5, self.t if hasattr(self, "t") else 0, np.float32).clip(-10, 10)
        return out

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.stacks = {}
        for k in ("front_depth", "back_depth"):
            first = self._frame()
            self.stacks[k] = [first] * self.frames
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        for k in self.stacks:
            self.stacks[k] = self.stacks[k][1:] + [self._frame()]
        reward = float(-np.sum(np.square(action)) + self.np_random.normal(0, 0.1))
        terminated = bool(self.np_random.random() < self.terminate_prob)
        truncated = self.t >= self.episode_len and not terminated
        return self._obs(), reward, terminated, truncated, {"success": False,
                                                            "flipped": terminated}


if SYNTH_ID not in gym.registry:
    gym.register(SYNTH_ID, entry_point=StackingDepthEnv)


@pytest.fixture
def stacking_env_cls():
    """The synthetic stacking env class."""
    return StackingDepthEnv


@pytest.fixture(autouse=True)
def _few_threads():
    """Two cores: one intra-op thread keeps small-network tests fast and deterministic."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def pendulum_config():
    """Factory of small, quick Pendulum-v1 DDPG run configs (MLP encoders); overrides by field name."""
    from flipper_rl.training.config import make_config

    def make(**overrides):
        values = dict(env_id="Pendulum-v1", total_steps=400, learning_starts=100,
                      eval_every=200, eval_episodes=1, checkpoint_every=200, log_every=100,
                      hidden=(32, 32), vector_dim=16, buffer_size=1000, torch_threads=1)
        return make_config("fast", overrides={**values, **overrides})

    return make


@pytest.fixture
def synth_config():
    """Factory of small configs on the synthetic stacking Dict env (conv encoders)."""
    from flipper_rl.training.config import make_config

    def make(**overrides):
        values = dict(env_id=SYNTH_ID, env_kwargs={"episode_len": 30, "terminate_prob": 0.02},
                      total_steps=120, learning_starts=40, batch_size=16, eval_every=60,
                      eval_episodes=1, checkpoint_every=30, log_every=20, conv_filters=(4, 8),
                      hidden=(32,), vector_dim=8, buffer_size=300, torch_threads=1)
        return make_config("fast", overrides={**values, **overrides})

    return make
