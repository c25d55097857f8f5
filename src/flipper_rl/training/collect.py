"""How the run skeleton gathers experience: one env in this process, or several in subprocesses or threads.

(The run-ahead collector, where each env steps on as soon as its action is chosen, is
:mod:`flipper_rl.training.runahead`.)

Both collectors do, per call of :meth:`step`: ask the agent for actions, step the env(s),
let the agent ``observe`` each transition, and call ``learn(n)`` for the agent's updates
(``n`` = transitions to learn after). They return the transitions (with the env index) so
that the skeleton does its bookkeeping (logs, evaluations, checkpoints) once for both.

- :class:`SingleEnv` keeps the exact order act, step, observe, learn, resets lazily with the
  agent's ``begin_episode`` options, and gives the agent the unwrapped env (an expert may read
  its true state). A run checkpointed at an episode end resumes bit for bit.
- :class:`VectorEnvs` runs ``num_envs`` envs in subprocesses (Gymnasium's AsyncVectorEnv,
  same-step autoreset) or in threads (``vector_env="threads"``: the same steps, bit for bit, without
  the pipes) and learns *while* they step: act on all, send the actions, run the
  updates due for the transitions observed so far, then receive and observe. On a 2-core
  machine the physics and the gradient updates then use both cores. Each worker sends back
  only the info entries the skeleton reads (:data:`STEP_INFO_KEYS`), and each transition names
  its env (``Transition.env_index``), so that a replay links it to that env's next step, not
  to the other env's step that arrived in between. Episodes restart inside
  the workers (seeded once, then from each env's own generator), so agents that need reset
  options or the env's true state (DAgger, ``needs_env``) or carry the memory of one episode in
  progress (recurrent agents, ``one_episode_at_a_time``) are refused, and a resumed run restarts every
  episode that was in flight (its stored transitions are kept): resume is exact for the
  agent, not for the episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from flipper_rl.agents.protocol import Transition
from flipper_rl.control.evaluation import FLIP_KEYS, SUCCESS_KEYS
from flipper_rl.envs.runahead import DEFAULT_LAG, RunAheadVectorEnv
from flipper_rl.envs.threaded import ThreadedVectorEnv
from flipper_rl.validation import check_choice

Learn = Callable[[int], None]

STEP_INFO_KEYS = (*SUCCESS_KEYS, *FLIP_KEYS, "curriculum_level")
"""The info entries a worker sends back with each step: what the run skeleton reads of a training
step (the episode's outcome, the curriculum level). The rest stays in the worker: Gymnasium pickles
every entry of every env's info through a pipe and merges them into arrays in the main process on
every step, while the workers wait for their next action (the flipper env's 22 entries cost about
0.5 ms of a 13 ms vector step, profiled on 2026-12-16)."""


class InfoSubset(gym.Wrapper):
    """Keeps only ``keys`` of each info dict (Gymnasium has observation filters but no info filter)."""

    def __init__(self, env: gym.Env, keys: tuple[str, ...]) -> None:
        super().__init__(env)
        self.keys = tuple(keys)

    def _subset(self, info: dict[str, Any]) -> dict[str, Any]:
        return {k: info[k] for k in self.keys if k in info}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, self._subset(info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._subset(info)


VECTOR_ENVS = ("subprocess", "threads", "runahead")
"""How several envs step: in subprocesses (Gymnasium's AsyncVectorEnv) or in threads of this process,
in lockstep (:class:`~flipper_rl.envs.threaded.ThreadedVectorEnv`) or each as soon as its action is
there (:class:`~flipper_rl.envs.runahead.RunAheadVectorEnv`, collected by
:class:`~flipper_rl.training.runahead.RunAheadEnvs`)."""


def vector_envs(make: Callable[[], gym.Env], num_envs: int, kind: str = "subprocess",
                info_keys: tuple[str, ...] | None = STEP_INFO_KEYS, lag: int = DEFAULT_LAG) -> gym.vector.VectorEnv:
    """``num_envs`` envs from ``make``, same-step autoreset, with ``step_async`` / ``step_wait``, as
    training collects.

    Args:
        make: Builds one env (called in each worker, or once per env in this process).
        num_envs: Number of envs.
        kind: One of :data:`VECTOR_ENVS`.
        info_keys: Info entries each env passes on (None: all of them; in subprocesses the rest never
            crosses the pipe).
        lag: With ``runahead``: steps an env may run ahead of the consumer.

    Raises:
        ValueError: Another ``kind``; a ``lag`` below 1.
    """
    check_choice("vector_env", kind, VECTOR_ENVS)

    def make_one() -> gym.Env:
        env = make()
        return env if info_keys is None else InfoSubset(env, info_keys)

    if kind == "threads":
        return ThreadedVectorEnv([make_one for _ in range(num_envs)])
    if kind == "runahead":
        return RunAheadVectorEnv([make_one for _ in range(num_envs)], lag=lag)
    return gym.vector.AsyncVectorEnv([make_one for _ in range(num_envs)],
                                     autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


SINGLE_ENV_ONLY = {
    "needs_env": "reads the env's true state or chooses its flights",
    "one_episode_at_a_time": "keeps the memory of the episode in progress and is not told which env it acts for",
}
"""Agent flags that :class:`VectorEnvs` refuses, and why (said in the error)."""


class SingleEnv:
    """One env in this process (the default)."""

    num_envs = 1

    def __init__(self, env: gym.Env, rng: np.random.Generator, to_env: Callable[[np.ndarray], Any]) -> None:
        self.env, self.rng, self.to_env = env, rng, to_env
        self.obs: Any = None

    def step(self, agent, learn: Learn) -> list[tuple[int, Transition]]:
        first = self.obs is None
        if first:  # reset lazily so a checkpoint at an episode end resumes exactly
            options = agent.begin_episode()
            self.obs, _ = self.env.reset(seed=int(self.rng.integers(2**31)), options=options)
        action = agent.act(self.obs, self.env.unwrapped)
        next_obs, reward, terminated, truncated, info = self.env.step(self.to_env(action))
        t = Transition(self.obs, action, float(reward), next_obs, bool(terminated), bool(truncated), info,
                       first=first)
        agent.observe(t)
        learn(1)
        self.obs = None if t.done else next_obs
        return [(0, t)]

    def curriculum_states(self, states: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
        """The env's curriculum level and window (a one-element list); with ``states``, set them."""
        if states is None:
            return [self.env.get_wrapper_attr("curriculum_state")]
        self.env.set_wrapper_attr("curriculum_state", states[0])
        return states

    def close(self) -> None:
        self.env.close()


class VectorEnvs:
    """``num_envs`` envs in subprocesses, stepping while the agent learns.

    Raises:
        ValueError: An agent that needs the env's true state or reset options (``needs_env``), or
            that acts on one episode at a time (``one_episode_at_a_time``: a recurrent memory).
    """

    def __init__(self, make: Callable[[], gym.Env], num_envs: int, rng: np.random.Generator,
                 to_env: Callable[[np.ndarray], Any], agent, kind: str = "subprocess") -> None:
        for refused, why in ((agent.needs_env, SINGLE_ENV_ONLY["needs_env"]),
                             (agent.one_episode_at_a_time, SINGLE_ENV_ONLY["one_episode_at_a_time"])):
            if refused:
                raise ValueError(f"num_envs={num_envs}: {type(agent).__name__} {why}, which only works with "
                                 "num_envs=1")
        self.num_envs, self.to_env = num_envs, to_env
        self.envs = vector_envs(make, num_envs, kind)
        obs, _ = self.envs.reset(seed=[int(s) for s in rng.integers(2**31, size=num_envs)])
        self.obs = [self._one(obs, i) for i in range(num_envs)]
        self.first = [True] * num_envs  # a resumed run starts every env's episode anew
        for _ in range(num_envs):
            agent.begin_episode()

    @staticmethod
    def _one(batch: Any, i: int) -> Any:
        if isinstance(batch, dict):
            return {k: v[i] for k, v in batch.items()}
        return batch[i]

    @staticmethod
    def _info(info: dict[str, Any], i: int) -> dict[str, Any]:
        """Env ``i``'s entries of a vector info dict (``_key`` masks say which envs have ``key``)."""
        skip = ("final_info", "final_obs")
        return {k: v[i] for k, v in info.items()
                if not k.startswith("_") and k not in skip and info.get("_" + k, [True] * (i + 1))[i]}

    def step(self, agent, learn: Learn) -> list[tuple[int, Transition]]:
        actions = np.stack([agent.act(o, None) for o in self.obs])
        self.envs.step_async(np.stack([self.to_env(a) for a in actions]))
        learn(self.num_envs)  # the workers simulate meanwhile
        next_obs, rewards, terms, truncs, info = self.envs.step_wait()
        out = []
        for i in range(self.num_envs):
            done = bool(terms[i] or truncs[i])
            if done:  # same-step autoreset: the step's own result sits in final_obs / final_info
                final, step_info = info["final_obs"][i], self._info(info["final_info"], i)
            else:
                final, step_info = self._one(next_obs, i), self._info(info, i)
            t = Transition(self.obs[i], actions[i], float(rewards[i]), final, bool(terms[i]), bool(truncs[i]),
                           step_info, env_index=i, first=self.first[i])
            agent.observe(t)
            if done:
                agent.begin_episode()
            self.obs[i], self.first[i] = self._one(next_obs, i), done
            out.append((i, t))
        return out

    def curriculum_states(self, states: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
        """Each env's curriculum level and window; with ``states``, set them (a resume: the episodes
        in flight, drawn before, do not count)."""
        if states is None:
            return list(self.envs.get_attr("curriculum_state"))
        self.envs.set_attr("curriculum_state", list(states))
        return states

    def close(self) -> None:
        self.envs.close()
