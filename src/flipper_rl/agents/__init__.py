"""Learning agents: networks, replay, exploration noise, DDPG, and their config.

Import the pieces from their modules (``flipper_rl.agents.algorithms.ddpg`` etc.); this
package file stays empty of imports so that ``import flipper_rl.agents`` is cheap
and cycle-free.
"""
