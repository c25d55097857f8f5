"""The controllers shipped with the package: their model cards and weight files (``pretrained/``).

A low layer (it reads files only), so that agents can start from a shipped policy
(``init_policy="pretrained-dagger"``) and :mod:`flipper_rl.agents.policies.load` can list them.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

PRETRAINED = "pretrained"
"""Name of the best shipped learned controller (what the README's main command shows)."""


def pretrained_dir() -> Path:
    """Folder of the shipped weights and model cards."""
    return Path(str(resources.files("flipper_rl").joinpath("control/pretrained")))


def shipped_policies() -> dict[str, dict]:
    """Every shipped controller's model card by name and alias (``pretrained/*.json``: algorithm,
    training command, reward, env steps, wall-clock, machine, evaluation figures, ``file``)."""
    cards: dict[str, dict] = {}
    for path in sorted(pretrained_dir().glob("*.json")):
        card = json.loads(path.read_text())
        for name in (card["name"], *card.get("aliases", [])):
            cards[name] = card
    return cards


def pretrained_path(name: str = PRETRAINED) -> Path:
    """Weights of a shipped controller (``pretrained``: the best one).

    Raises:
        FileNotFoundError: No shipped controller of that name.
    """
    cards = shipped_policies()
    if name not in cards:
        raise FileNotFoundError(f"no shipped policy {name!r}; shipped: {', '.join(cards)}")
    return pretrained_dir() / cards[name]["file"]


def policy_path(spec: str) -> Path:
    """A shipped name (``pretrained``, ``pretrained-dagger``, ...) as its weights, anything else as a path."""
    return pretrained_path(spec) if spec.startswith(PRETRAINED) else Path(spec)
