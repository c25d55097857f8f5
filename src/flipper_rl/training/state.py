"""What a run carries across a restart: its counters and the contents of ``last.pt``.

``last.pt`` holds the config, the deployable policy, the agent's full state, the counters
(:class:`RunState`), every RNG and each training env's curriculum (level and window), so that a run
resumed from it continues exactly as the uninterrupted one would. :func:`last_checkpoint` builds it,
:func:`restore` puts a freshly built run back in the saved state.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

RESUME_KEYS = ("config", "agent", "run", "rng", "torch_rng")
"""Entries of ``last.pt`` that a resume needs."""


@dataclass
class RunState:
    """Counters of a run (saved in ``last.pt``)."""

    step: int = 0
    episode: int = 0
    updates: int = 0
    wall_s: float = 0.0
    next_eval: int | None = None
    next_checkpoint: int | None = None
    last_eval_step: int = -1
    best_key: list[float] | None = None
    last_eval: dict[str, Any] | None = None
    finished: bool = False


def last_checkpoint(config: dict[str, Any], policy: dict[str, Any], agent, state: RunState,
                    rng: np.random.Generator, curriculum: list[dict[str, Any]] | None) -> dict[str, Any]:
    """The contents of ``last.pt`` (torch's global RNG is read here).

    Args:
        config: The run config as JSON.
        policy: The deployable policy's payload.
        agent: The agent (its full ``state_dict``).
        state: The run's counters.
        rng: The run's env-reset generator.
        curriculum: Each training env's curriculum state (``curriculum_states()`` of the run's collector),
            or None without a curriculum.
    """
    return {"kind": "last", "config": config, "policy": policy, "agent": agent.state_dict(),
            "run": dataclasses.asdict(state), "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
            "curriculum": curriculum}


def restore(ckpt: dict[str, Any], agent, rng: np.random.Generator) -> RunState:
    """Put ``agent``, ``rng`` and torch's global RNG back as ``ckpt`` saved them; returns the counters.

    Called after the agent is built: its construction draws from torch's RNG, which is then set.
    """
    agent.load_state_dict(ckpt["agent"])
    state = RunState(**ckpt["run"])
    rng.bit_generator.state = ckpt["rng"]
    torch.set_rng_state(ckpt["torch_rng"])
    return state
