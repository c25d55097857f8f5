"""The run-ahead collector (``vector_env="runahead"``): each env steps on as soon as its action is chosen.

With :class:`~flipper_rl.training.collect.VectorEnvs` every vector step waits for the slower env.
:class:`RunAheadEnvs` takes the envs' transitions one at a time, in a fixed order (env 0's step t,
env 1's step t, ..., env 0's step t+1, ...), and for each, at once: observes it, chooses that env's
next action and sends it, then lets the agent learn one transition's worth (``learn(1)``), so that
env steps again while this thread learns, and waits for and works on the others.
An env that ends its step first no longer idles until the slowest one ends.

Reproducible: everything the agent does (``act``, ``observe``, ``update``, ``begin_episode``)
happens in this thread in that fixed order, and each env is stepped by its own thread in the order
of its own actions, so the same seed gives the same transitions, the same draws and the same
weights, bit for bit, however the threads are scheduled (tested). It is not the lockstep run: the
agent sees its calls in another order (env 1's transition is observed after env 0's next action
is chosen), so a ``runahead`` run differs from a ``threads`` or ``subprocess`` run of the same seed.

The bound is one step: an env's next action is chosen from the observation its last step
returned, after this thread took that step, so each env has at most one step in flight and runs
at most one step ahead of the merged stream. A longer bound would need the action of an env to be
chosen in its own thread before the learner has taken the other envs' earlier steps; the
:class:`~flipper_rl.agents.protocol.Agent` protocol does not allow that reproducibly: ``act`` draws
from the agent's shared generators (the warm-up's, the exploration noise's, whose state an episode
carries), reads the count of observed transitions (the end of the warm-up), and reads the live
networks that ``update`` changes in place. Open-loop ``bench env`` runs with queued actions and a
longer bound (:data:`~flipper_rl.envs.runahead.DEFAULT_LAG`).

Checkpoints are taken (at episode ends) while every env has its next step in flight: the agent's
state includes the draws of those actions, and each env's curriculum state is read after its
step in flight (a resumed run restarts every episode, as for :class:`VectorEnvs`).
"""

from __future__ import annotations

import numpy as np

from flipper_rl.agents.protocol import Transition
from flipper_rl.training.collect import Learn, VectorEnvs


class RunAheadEnvs(VectorEnvs):
    """``num_envs`` envs in threads (:class:`~flipper_rl.envs.runahead.RunAheadVectorEnv`), each
    stepping as soon as its action is chosen; transitions taken in a fixed order.

    Args: as :class:`~flipper_rl.training.collect.VectorEnvs` (``kind`` is ``"runahead"``).

    Raises:
        ValueError: As :class:`~flipper_rl.training.collect.VectorEnvs` (agents that need one env).
    """

    def __init__(self, make, num_envs: int, rng: np.random.Generator, to_env, agent,
                 kind: str = "runahead") -> None:
        if kind != "runahead":
            raise ValueError(f"vector_env={kind!r}: RunAheadEnvs steps 'runahead' envs only")
        super().__init__(make, num_envs, rng, to_env, agent, kind)
        self.actions: list[np.ndarray | None] = [None] * num_envs
        self.started = False

    def _send(self, agent, i: int) -> None:
        """Choose env ``i``'s next action and hand it to that env's thread."""
        self.actions[i] = agent.act(self.obs[i], None)
        self.envs.send(i, self.to_env(self.actions[i]))

    def step(self, agent, learn: Learn) -> list[tuple[int, Transition]]:
        """One transition of each env, in env order; each env already steps on when it is returned."""
        if not self.started:  # the first actions: every env starts on its reset observation
            for i in range(self.num_envs):
                self._send(agent, i)
            self.started = True
        out = []
        for i in range(self.num_envs):
            obs, reward, terminated, truncated, info, final_obs, final_info = self.envs.recv(i)
            done = bool(terminated or truncated)
            t = Transition(self.obs[i], self.actions[i], float(reward), final_obs if done else obs,
                           bool(terminated), bool(truncated), final_info if done else info,
                           env_index=i, first=self.first[i])
            agent.observe(t)
            if done:
                agent.begin_episode()
            self.obs[i], self.first[i] = obs, done
            self._send(agent, i)
            learn(1)  # while env i steps on (its action is chosen before this update, as VectorEnvs' are)
            out.append((i, t))
        return out
