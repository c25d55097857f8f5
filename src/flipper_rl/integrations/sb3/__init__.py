"""Stable-Baselines3 interoperability: the features extractor and the logged baselines.

``from flipper_rl.integrations.sb3 import FlipperFeaturesExtractor`` works; the extractor's module
(which imports torch and stable-baselines3, a dev dependency) is imported on that first access, not
with this package, so :mod:`~flipper_rl.integrations.sb3.baseline`'s config stays cheap to import.
"""

from __future__ import annotations

from typing import Any

__all__ = ["FlipperFeaturesExtractor"]


def __getattr__(name: str) -> Any:
    if name == "FlipperFeaturesExtractor":
        from flipper_rl.integrations.sb3.extractor import FlipperFeaturesExtractor

        return FlipperFeaturesExtractor
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
