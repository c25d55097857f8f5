"""flipper_rl: learned flipper control for tracked robots on stairs.

Importing the package registers ``flipper_rl/FlipperStairs-v0`` (a flight up, 150 steps),
``flipper_rl/FlipperTerrain-v0`` (every terrain, default the ``mixed`` course, 400 steps) and
``flipper_rl/PassengerChair-v0`` (the chair that carries a person) with Gymnasium.

The registration waits for Gymnasium: done at once if it is imported already, else as soon as
anything imports it, before that import returns. Importing Gymnasium (and NumPy with it) takes
about half the start-up of ``flipper-rl --help``, which needs neither.

On Linux without a display (no ``DISPLAY`` / ``WAYLAND_DISPLAY``) and without ``MUJOCO_GL``, importing
the package sets ``MUJOCO_GL=egl``: MuJoCo picks its OpenGL backend once, when it is first imported,
and its default (GLFW) cannot render without a display. A ``MUJOCO_GL`` already set is kept.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import os
import sys
from typing import Any


def _default_gl() -> None:
    """Set ``MUJOCO_GL=egl`` where GLFW cannot work (headless Linux) and the user has chosen nothing.

    Here, before any module of the package imports ``mujoco``: MuJoCo reads the variable on import,
    so setting it later (when a renderer is made) comes too late. With a display GLFW is kept, and
    EGL does not exist off Linux.
    """
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and headless and "MUJOCO_GL" not in os.environ:
        os.environ["MUJOCO_GL"] = "egl"


_default_gl()

__version__ = "0.1.0"

ENV_ID = "flipper_rl/FlipperStairs-v0"
MAX_EPISODE_STEPS = 150

TERRAIN_ENV_ID = "flipper_rl/FlipperTerrain-v0"
"""The same env for the multi-terrain courses: a mixed course is several flights long."""
TERRAIN_MAX_EPISODE_STEPS = 400

DISCRETE_ENV_ID = "flipper_rl/FlipperStairsDiscrete-v0"
"""The stairs env with the paper's future-work discrete actions: 9 moves of the two flipper targets."""

PASSENGER_ENV_ID = "flipper_rl/PassengerChair-v0"
"""The chair that carries a person: ``tracked-chair-cushion`` with a passenger drawn per episode (40-120 kg and
their centre of mass), every lever (flippers, seat, belt speed), flights up and down and mixed courses, at
the 1.25 ms physics step where the seat's ride figures converge (docs/comfort.md)."""
PASSENGER_ENV_KWARGS: dict[str, Any] = {
    "terrain": "carry-random", "robot": "tracked-chair-cushion", "randomization": "passenger",
    "actions": ("flippers", "seat", "speed"), "proprioception": True, "physics_dt_s": 0.00125,
}

FLIPPER_ENV_IDS = (ENV_ID, TERRAIN_ENV_ID, PASSENGER_ENV_ID)
"""The ids of the continuous flipper env (the discrete one wraps it): what the reference controllers drive."""

_ENVS: dict[str, dict[str, Any]] = {
    ENV_ID: dict(entry_point="flipper_rl.envs.flipper:FlipperStairsEnv", max_episode_steps=MAX_EPISODE_STEPS),
    DISCRETE_ENV_ID: dict(entry_point="flipper_rl.envs.discrete:make_discrete_env",
                          max_episode_steps=MAX_EPISODE_STEPS),
    TERRAIN_ENV_ID: dict(entry_point="flipper_rl.envs.flipper:FlipperStairsEnv",
                         max_episode_steps=TERRAIN_MAX_EPISODE_STEPS, kwargs={"terrain": "mixed"}),
    PASSENGER_ENV_ID: dict(entry_point="flipper_rl.envs.flipper:FlipperStairsEnv",
                           max_episode_steps=TERRAIN_MAX_EPISODE_STEPS, kwargs=PASSENGER_ENV_KWARGS),
}
"""Gymnasium id -> ``register`` arguments of every env of the package."""


def _register_envs() -> None:
    from gymnasium.envs.registration import register, registry

    for env_id, spec in _ENVS.items():
        if env_id not in registry:
            register(id=env_id, **spec)


class _RegisterWithGymnasium(importlib.abc.MetaPathFinder):
    """Finds ``gymnasium`` as the other finders do, and registers the envs once its package has run."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)  # once, and so that the lookup below finds the real spec
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module: Any) -> None:
            exec_module(module)
            _register_envs()

        spec.loader.exec_module = exec_then_register
        return spec


if "gymnasium" in sys.modules:
    _register_envs()
else:
    sys.meta_path.insert(0, _RegisterWithGymnasium())
