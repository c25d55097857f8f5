"""SB3 interoperability: SAC with the package's features extractor learns with a real CNN."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import flipper_rl

sb3 = pytest.importorskip("stable_baselines3")


def test_sb3_sac_with_the_extractor_builds_a_small_cnn_and_trains():
    from flipper_rl.agents.encoder import ConvBranch
    from flipper_rl.integrations.sb3.extractor import FlipperFeaturesExtractor

    env = gym.make(flipper_rl.ENV_ID, max_episode_steps=20)
    plain = sb3.SAC("MultiInputPolicy", env, buffer_size=100, device="cpu")
    ours = sb3.SAC("MultiInputPolicy", env, buffer_size=100, learning_starts=8, batch_size=8, device="cpu", seed=0,
                   policy_kwargs={"features_extractor_class": FlipperFeaturesExtractor,
                                  "features_extractor_kwargs": {"conv_filters": (8, 16)}, "net_arch": [64, 64]})
    count = lambda m: sum(p.numel() for p in m.policy.parameters())  # noqa: E731
    assert count(plain) > 10_000_000 and count(ours) < 1_000_000  # flattened MLP vs conv branches
    assert any(isinstance(m, ConvBranch) for m in ours.policy.actor.features_extractor.modules())
    before = [p.detach().clone() for p in ours.policy.actor.parameters()]
    ours.learn(24)
    assert any(not np.allclose(a.numpy(), b.detach().numpy()) for a, b in zip(before, ours.policy.actor.parameters(),
                                                                                strict=True))
    action, _ = ours.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (2,) and np.all(np.abs(action) <= 1)


def test_sb3_ppo_builds_with_the_extractor_defaults():
    """PPO's orthogonal initialisation writes the conv weights through a view: the extractor's default
    layout must allow it (a channels_last default crashed PPO at construction)."""
    from flipper_rl.integrations.sb3.extractor import FlipperFeaturesExtractor

    env = gym.make(flipper_rl.ENV_ID, max_episode_steps=20)
    model = sb3.PPO("MultiInputPolicy", env, n_steps=16, batch_size=8, n_epochs=1, device="cpu", seed=0,
                    policy_kwargs={"features_extractor_class": FlipperFeaturesExtractor,
                                   "features_extractor_kwargs": {"conv_filters": (8, 16)}, "net_arch": [32]})
    model.learn(16)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (2,)
