"""Algorithms by name (the command line's named presets are :mod:`flipper_rl.training.presets`).

Adding an algorithm: write ``flipper_rl/agents/algorithms/NAME.py`` with a config
dataclass and an agent class (see :mod:`flipper_rl.agents.protocol`), then add
one line to :data:`ALGORITHMS`. Modules are imported only when used, so the
command line stays fast and no algorithm depends on another.
"""

from __future__ import annotations

import importlib

ALGORITHMS: dict[str, tuple[str, str, str]] = {
    "ddpg": ("flipper_rl.agents.algorithms.ddpg", "DDPGConfig", "DDPG"),
    "dagger": ("flipper_rl.agents.algorithms.dagger", "DAggerConfig", "DAgger"),
    "rdagger": ("flipper_rl.agents.algorithms.rdagger", "RDAggerConfig", "RDAgger"),
    "distil": ("flipper_rl.agents.algorithms.distil", "DistilConfig", "Distil"),
    "td3": ("flipper_rl.agents.algorithms.td3", "TD3Config", "TD3"),
    "sac": ("flipper_rl.agents.algorithms.sac", "SACConfig", "SAC"),
    "sac-lag": ("flipper_rl.agents.algorithms.sac_lag", "SACLagConfig", "SACLag"),
    "td3-lag": ("flipper_rl.agents.algorithms.td3_lag", "TD3LagConfig", "TD3Lag"),
    "dqn": ("flipper_rl.agents.algorithms.dqn", "DQNConfig", "DQN"),
    "naf": ("flipper_rl.agents.algorithms.naf", "NAFConfig", "NAF"),
    "rsac": ("flipper_rl.agents.algorithms.rsac", "RSACConfig", "RSAC"),
}
"""name -> (module, config class, agent class)."""


def algorithm(name: str) -> tuple[type, type]:
    """(config class, agent class) of a registered algorithm.

    Raises:
        ValueError: Unknown name, listing the known ones.
    """
    if name not in ALGORITHMS:
        raise ValueError(f"algo={name!r} is not known; allowed: {', '.join(ALGORITHMS)}")
    module, config_cls, agent_cls = ALGORITHMS[name]
    mod = importlib.import_module(module)
    return getattr(mod, config_cls), getattr(mod, agent_cls)
