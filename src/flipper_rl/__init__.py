"""flipper_rl: learned flipper control for tracked robots on stairs.

Importing the package registers ``flipper_rl/FlipperStairs-v0`` (a flight up, 150 steps) and
``flipper_rl/FlipperTerrain-v0`` (every terrain, default the ``mixed`` course, 400 steps) with Gymnasium.
"""

from gymnasium.envs.registration import register

__version__ = "0.1.0"

ENV_ID = "flipper_rl/FlipperStairs-v0"
MAX_EPISODE_STEPS = 150

register(
    id=ENV_ID,
    entry_point="flipper_rl.envs.flipper:FlipperStairsEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
)

TERRAIN_ENV_ID = "flipper_rl/FlipperTerrain-v0"
"""The same env for the multi-terrain courses: a mixed course is several flights long."""
TERRAIN_MAX_EPISODE_STEPS = 400

DISCRETE_ENV_ID = "flipper_rl/FlipperStairsDiscrete-v0"
"""The stairs env with the paper's future-work discrete actions: 9 moves of the two flipper targets."""

register(
    id=DISCRETE_ENV_ID,
    entry_point="flipper_rl.envs.discrete:make_discrete_env",
    max_episode_steps=MAX_EPISODE_STEPS,
)

register(
    id=TERRAIN_ENV_ID,
    entry_point="flipper_rl.envs.flipper:FlipperStairsEnv",
    max_episode_steps=TERRAIN_MAX_EPISODE_STEPS,
    kwargs={"terrain": "mixed"},
)
