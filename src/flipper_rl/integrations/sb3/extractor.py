"""Stable-Baselines3 interoperability: a features extractor for this env's Dict observation.

SB3's ``MultiInputPolicy`` treats a Box as an image only if it is uint8 in [0, 255], so on
FlipperStairs-v0 (float depth in metres) it silently flattens each 4x34x34 depth stack into
its MLP (SAC: 12.2 M weights), and its default CNN would not fit 34x34 anyway (it needs 36x36).
This extractor is the project's own observation encoder (:func:`~flipper_rl.agents.networks.build_encoder`:
a conv branch per camera, a dense branch per vector entry), sized for 34x34 depth on a CPU::

    from stable_baselines3 import SAC
    from flipper_rl.integrations.sb3 import FlipperFeaturesExtractor

    model = SAC("MultiInputPolicy", env, policy_kwargs={
        "features_extractor_class": FlipperFeaturesExtractor,
        "features_extractor_kwargs": {"conv_filters": (8, 16)},   # any NetConfig field
        "net_arch": [256, 256]})

SB3's env checker still prints its notes about float images and the 36x36 minimum of its
default CNN: they concern the CNN this extractor replaces. The privileged state (if the env
has it) is never read. Importing this module imports stable-baselines3 (a dev dependency).
"""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from flipper_rl.agents.encoder import build_encoder
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec


class FlipperFeaturesExtractor(BaseFeaturesExtractor):
    """The project's observation encoder as an SB3 features extractor.

    Args:
        observation_space: The env's Dict (or Box) observation space.
        channels_last: Conv weights and inputs in channels_last layout: faster on CPUs, but PPO's and
            A2C's orthogonal initialisation (``ortho_init``) cannot write such weights, so the
            default is SB3's usual layout; SAC and TD3 may pass True.
        **network: :class:`~flipper_rl.agents.net_config.NetConfig` fields (``net``, ``conv_filters``,
            ``vector_dim``, ...); the trunk after the extractor is SB3's ``net_arch``.
    """

    def __init__(self, observation_space: spaces.Space, channels_last: bool = False, **network: Any) -> None:
        cfg = NetConfig(**network)
        spec = ObsSpec.from_space(_float_images(observation_space)).without(PRIVILEGED_KEY)
        encoder = build_encoder(spec, cfg, channels_last)
        super().__init__(observation_space, encoder.features_dim)
        self.encoder = encoder
        self.is_dict = isinstance(observation_space, spaces.Dict)

    def forward(self, observations: dict[str, torch.Tensor] | torch.Tensor) -> torch.Tensor:
        """``(B, features_dim)`` features of a batch of observations."""
        obs = observations if self.is_dict else {"obs": observations}
        return self.encoder(obs)


def _float_images(space: spaces.Space) -> spaces.Space:
    """The space with uint8 image Boxes as float Boxes: SB3 hands uint8 images over already scaled to
    [0, 1] floats, so the encoder's layout is the same."""
    if isinstance(space, spaces.Dict):
        return spaces.Dict({k: _float_images(v) for k, v in space.spaces.items()})
    if isinstance(space, spaces.Box) and space.dtype == "uint8" and len(space.shape) == 3:
        return spaces.Box(0.0, 1.0, space.shape, "float32")
    return space
