"""Several envs in one process, each stepped in its own thread: a vector env without pipes.

MuJoCo's Python bindings release the GIL inside ``mj_step`` and ``mj_multiRay``, which are most of an env
step here (the profile in docs/results.md), so two envs' physics can run on two cores at once while
the Python around them takes turns. There are no worker processes, no pickled observations and
no copies through pipes; what is lost is the isolation of a subprocess (one env's crash is this
process's).

:class:`ThreadedVectorEnv` is Gymnasium's :class:`~gymnasium.vector.SyncVectorEnv` (its reset,
attribute access, batching of observations and ``final_obs`` / ``final_info`` of the same-step
autoreset) with :meth:`~ThreadedVectorEnv.step` split into :meth:`~ThreadedVectorEnv.step_async` and
:meth:`~ThreadedVectorEnv.step_wait`, as :class:`~gymnasium.vector.AsyncVectorEnv` has them, so that a
training run learns while the envs step. Each env is the object a single env would be and takes
the same calls in the same order, so its trajectory is bit for bit the single env's.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from copy import deepcopy
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import concatenate, iterate


def step_one(env, action) -> tuple[Any, float, bool, bool, dict, Any, dict | None]:
    """One env's step and, when its episode ends, its reset (same-step autoreset), in a worker thread."""
    obs, reward, terminated, truncated, info = env.step(action)
    if not (terminated or truncated):
        return obs, reward, terminated, truncated, info, None, None
    next_obs, reset_info = env.reset()
    return next_obs, reward, terminated, truncated, reset_info, obs, info


def batch_results(vec: SyncVectorEnv, results) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
    """``vec.step``'s return from one :func:`step_one` result per env, in env order, as
    ``SyncVectorEnv`` batches them (infos merged, ``final_obs`` / ``final_info`` where an episode ended)."""
    infos: dict[str, Any] = {}
    for i, (obs, reward, terminated, truncated, info, final_obs, final_info) in enumerate(results):
        vec._env_obs[i], vec._rewards[i] = obs, reward
        vec._terminations[i], vec._truncations[i] = terminated, truncated
        if final_obs is not None:
            infos = vec._add_info(infos, {"final_obs": final_obs, "final_info": final_info}, i)
        infos = vec._add_info(infos, info, i)
    vec._observations = concatenate(vec.single_observation_space, vec._env_obs, vec._observations)
    vec._autoreset_envs = np.logical_or(vec._terminations, vec._truncations)
    return (deepcopy(vec._observations) if vec.copy else vec._observations, np.copy(vec._rewards),
            np.copy(vec._terminations), np.copy(vec._truncations), infos)


class ThreadedVectorEnv(SyncVectorEnv):
    """``SyncVectorEnv`` whose envs step in parallel threads (same-step autoreset only).

    Args:
        env_fns: Functions that build the envs.
        copy: Return copies of the batched observations (as ``SyncVectorEnv``).
    """

    def __init__(self, env_fns, copy: bool = True) -> None:
        super().__init__(env_fns, copy=copy, autoreset_mode=AutoresetMode.SAME_STEP)
        self._pool = ThreadPoolExecutor(max_workers=self.num_envs, thread_name_prefix="env")
        self._pending: list[Future] | None = None

    def step_async(self, actions) -> None:
        """Start every env's step on ``actions`` (one row per env); collect with :meth:`step_wait`."""
        if self._pending is not None:
            raise RuntimeError("step_async() twice without step_wait()")
        self._pending = [self._pool.submit(step_one, env, action)
                         for env, action in zip(self.envs, iterate(self.action_space, actions), strict=True)]

    def step_wait(self):
        """The batched results of the step :meth:`step_async` started (infos merged in env order)."""
        if self._pending is None:
            raise RuntimeError("step_wait() without step_async()")
        results, self._pending = [f.result() for f in self._pending], None
        return batch_results(self, results)

    def step(self, actions):
        """Step every env at once (:meth:`step_async` then :meth:`step_wait`)."""
        self.step_async(actions)
        return self.step_wait()

    def close_extras(self, **kwargs) -> None:
        if self._pending is not None:
            for f in self._pending:
                f.cancel()
            self._pending = None
        self._pool.shutdown(wait=True)
        super().close_extras(**kwargs)
