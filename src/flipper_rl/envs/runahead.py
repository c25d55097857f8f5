"""Several envs in one process, each in its own thread, each stepping as soon as its action is there.

:class:`~flipper_rl.envs.threaded.ThreadedVectorEnv` steps its envs in lockstep: a vector step
ends when the slower env ends, and the faster one waits. Here each env has a thread of its own
with an inbox of actions and an outbox of results: :meth:`RunAheadVectorEnv.send` queues one
action for one env, :meth:`RunAheadVectorEnv.recv` takes that env's next result. Whoever consumes
the results chooses the order in which it takes them (the training collector,
:mod:`flipper_rl.training.runahead`: env 0's step t, env 1's step t, env 0's step t+1, ...), so the
order never depends on which thread was quicker, and each env, stepped by one thread in the order
of its own actions, follows the single env's trajectory bit for bit.

The run-ahead is bounded: an env starts a step only while fewer than ``lag`` of its steps are
started and not yet taken by :meth:`~RunAheadVectorEnv.recv`; beyond that its thread blocks. With
actions queued ahead (``bench env`` replays a recorded sequence) an env may thus be up to ``lag``
steps ahead of the consumer; when each action depends on the last result (training) one step is
in flight per env whatever ``lag`` is.

An env's step must not write into the arrays of an observation it returned earlier (the project's
envs return fresh arrays): the consumer may still read a result while that env steps on.
"""

from __future__ import annotations

import queue
import threading
from concurrent.futures import Future
from typing import Any

from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import iterate

from flipper_rl.envs.threaded import batch_results, step_one
from flipper_rl.validation import check_number

DEFAULT_LAG = 4
"""Steps an env may run ahead of the consumer by default: enough to ride out one slow step of the
other env (a reset, a contact-rich climb) without filling memory with results nobody reads yet."""

_STOP = object()


class _Failed:
    """An exception an env raised in its thread, carried to the consumer's :meth:`recv`."""

    def __init__(self, error: BaseException) -> None:
        self.error = error


class _Worker:
    """One env and the thread that steps it."""

    def __init__(self, env, lag: int, name: str) -> None:
        self.env = env
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.outbox: queue.SimpleQueue = queue.SimpleQueue()
        self.slots = threading.Semaphore(lag)  # released by the consumer's recv: the bound
        self.started = 0  # steps begun (the thread's count)
        self.taken = 0  # results received (the consumer's count)
        self.sent = 0  # actions queued (the consumer's count)
        self.closing = False
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            item = self.inbox.get()
            if item is _STOP or self.closing:
                return
            kind, payload = item
            if kind == "call":
                fn, future = payload
                try:
                    future.set_result(fn(self.env))
                except BaseException as error:  # noqa: BLE001 - handed to the caller
                    future.set_exception(error)
                continue
            self.slots.acquire()
            if self.closing:
                return
            self.started += 1
            try:
                result: Any = step_one(self.env, payload)
            except BaseException as error:  # noqa: BLE001 - raised again in the consumer's recv
                result = _Failed(error)
            self.outbox.put(result)

    def call(self, fn) -> Future:
        """``fn(env)`` in this env's thread, after every action queued before it."""
        future: Future = Future()
        self.inbox.put(("call", (fn, future)))
        return future

    def stop(self) -> None:
        self.closing = True
        self.inbox.put(_STOP)
        self.slots.release()  # a thread waiting for a slot wakes and sees ``closing``
        self.thread.join()


class RunAheadVectorEnv(SyncVectorEnv):
    """``num_envs`` envs, each stepped by its own thread as soon as its action is queued (same-step
    autoreset), at most ``lag`` steps ahead of the consumer.

    :meth:`send` / :meth:`recv` step one env; :meth:`step` (and ``step_async`` / ``step_wait``)
    step all, batched as ``SyncVectorEnv`` does, so the class also serves where a vector env is
    expected. ``call``, ``get_attr`` and ``set_attr`` run in each env's thread after the actions
    queued before them; :meth:`reset` needs every sent step received.

    Args:
        env_fns: Functions that build the envs.
        lag: Steps of one env that may be started and not yet received (>= 1).
        copy: Return copies of the batched observations of :meth:`step` (as ``SyncVectorEnv``).

    Raises:
        ValueError: ``lag`` not a whole number from 1 to 1,000,000.
    """

    def __init__(self, env_fns, lag: int = DEFAULT_LAG, copy: bool = True) -> None:
        self.lag = check_number("lag", lag, ge=1, le=1_000_000, integer=True)
        super().__init__(env_fns, copy=copy, autoreset_mode=AutoresetMode.SAME_STEP)
        self._workers = [_Worker(env, self.lag, f"runahead-env{i}") for i, env in enumerate(self.envs)]

    # --- one env ----------------------------------------------------------------------------
    def send(self, i: int, action) -> None:
        """Queue ``action`` for env ``i``; its thread steps it once fewer than ``lag`` of its
        steps are unreceived."""
        worker = self._workers[i]
        worker.sent += 1
        worker.inbox.put(("step", action))

    def recv(self, i: int) -> tuple[Any, float, bool, bool, dict, Any, dict | None]:
        """Env ``i``'s next result, waiting for it: ``(obs, reward, terminated, truncated, info,
        final_obs, final_info)``; when the step ended an episode, ``obs`` and ``info`` are the next
        episode's reset and ``final_obs`` / ``final_info`` the step's own (else both None).

        Raises:
            RuntimeError: Nothing was sent to env ``i`` that it has not returned, or its step
                raised (chained).
        """
        worker = self._workers[i]
        if worker.taken >= worker.sent:
            raise RuntimeError(f"recv({i}): env {i} has no step in flight (send an action first)")
        result = worker.outbox.get()
        worker.taken += 1
        worker.slots.release()
        if isinstance(result, _Failed):
            raise RuntimeError(f"env {i} raised in its step {worker.taken - 1}: {result.error!r}") from result.error
        return result

    def in_flight(self, i: int) -> int:
        """Env ``i``'s actions sent and not yet received (its steps queued, running or done)."""
        worker = self._workers[i]
        return worker.sent - worker.taken

    def steps_started(self, i: int) -> int:
        """Steps env ``i``'s thread has begun so far (the bound's witness: at most received + ``lag``)."""
        return self._workers[i].started

    # --- all envs ---------------------------------------------------------------------------
    def step_async(self, actions) -> None:
        """Send each env its row of ``actions``."""
        for i, action in enumerate(iterate(self.action_space, actions)):
            self.send(i, action)

    def step_wait(self):
        """Receive one result from each env, batched as ``SyncVectorEnv.step`` returns them."""
        return batch_results(self, [self.recv(i) for i in range(self.num_envs)])

    def step(self, actions):
        """Step every env once (:meth:`step_async` then :meth:`step_wait`)."""
        self.step_async(actions)
        return self.step_wait()

    def reset(self, *, seed=None, options=None):
        """``SyncVectorEnv.reset``, in this thread while every env's thread is idle.

        Raises:
            RuntimeError: An env has a step in flight.
        """
        busy = [i for i in range(self.num_envs) if self.in_flight(i)]
        if busy:
            raise RuntimeError(f"reset() with steps in flight in envs {busy}: recv them first")
        return super().reset(seed=seed, options=options)

    def _check_callable(self, what: str) -> None:
        """Refuse a call that would queue behind steps the bound holds back (it would wait forever)."""
        held = [i for i in range(self.num_envs) if self.in_flight(i) > self.lag]
        if held:
            raise RuntimeError(f"{what} with more than lag={self.lag} steps in flight in envs {held}: recv them first")

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``SyncVectorEnv.call``, each env's part in its own thread (never during its step).

        Raises:
            RuntimeError: An env has more than ``lag`` steps in flight (its thread waits for a recv).
        """
        def one(env):
            value = env.get_wrapper_attr(name)
            return value(*args, **kwargs) if callable(value) else value

        self._check_callable(f"call({name!r})")
        return tuple(f.result() for f in [w.call(one) for w in self._workers])

    def set_attr(self, name: str, values) -> None:
        """``SyncVectorEnv.set_attr``, each env's part in its own thread (never during its step).

        Raises:
            RuntimeError: As :meth:`call`; ``values`` not one per env.
        """
        self._check_callable(f"set_attr({name!r})")
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr({name!r}): {len(values)} values for {self.num_envs} envs")
        futures = [w.call(lambda env, v=v: env.set_wrapper_attr(name, v))
                   for w, v in zip(self._workers, values, strict=True)]
        for f in futures:
            f.result()

    def close_extras(self, **kwargs) -> None:
        for worker in getattr(self, "_workers", []):
            worker.stop()  # after the step it is in, if any
        super().close_extras(**kwargs)
