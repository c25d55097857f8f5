"""flipper_rl: learned flipper control for tracked robots on stairs.

Importing the package registers ``flipper_rl/FlipperStairs-v0`` with Gymnasium.
"""

from gymnasium.envs.registration import register

__version__ = "0.1.0"

ENV_ID = "flipper_rl/FlipperStairs-v0"
MAX_EPISODE_STEPS = 150

register(
    id=ENV_ID,
    entry_point="flipper_rl.env:FlipperStairsEnv",
    max_episode_steps=MAX_EPISODE_STEPS,
)
