"""Many independent tasks on Ray: the one loop of sweeps and robustness matrices.

:func:`run_tasks` starts Ray (in-process and local, or joining a cluster at ``address``), runs one
task per item with a progress bar, keeps going when a task fails (its error is its outcome), and
shuts Ray down however it ends. A local Ray gets the watchdog of :mod:`~flipper_rl.experiments.ray_watchdog`,
which ends Ray's processes if the driver is killed (SIGKILL included), so a killed sweep or matrix
leaves no worker writing behind it.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from typing import Any

from flipper_rl.experiments.ray_watchdog import poke, start_watchdog, stop_watchdog


@dataclasses.dataclass(frozen=True)
class TaskFailure:
    """The outcome of a task that raised: ``error`` is what the task raised (not Ray's wrapper)."""

    error: BaseException


def run_tasks(fn: Callable[[Any], Any], items: Sequence[Any], *, names: Sequence[str], desc: str, unit: str,
              address: str | None = None, local_cpus: int | None = None, cpus: Sequence[float] | None = None,
              max_in_flight: int | None = None, sizes: Sequence[int] | None = None, initial: int = 0,
              total: int | None = None, on_failure: str = "", progress: bool = True) -> list[Any]:
    """``fn(item)`` of every item as a Ray task; returns each outcome (its result or a :class:`TaskFailure`).

    Args:
        fn: A module-level function (Ray ships it to the workers by reference).
        items: Its arguments, one task each.
        names: How each task is named on the bar and in a failure's message.
        desc: The bar's title, and the start of a failure's message.
        unit: The bar's unit.
        address: A Ray cluster to join; None: a local Ray in this process, with the watchdog.
        local_cpus: CPUs of a local Ray (default: this machine's cores).
        cpus: CPUs each task reserves (default 1 each).
        max_in_flight: At most this many tasks submitted at once (default: all; the cluster queues them).
        sizes: How far each task moves the bar (default 1).
        initial: Where the bar starts (work done before, e.g. by an earlier, interrupted try).
        total: The bar's end (default ``initial`` plus the sizes).
        on_failure: Appended to a failure's message (what the failure leaves, how to retry).
        progress: Show the bar.

    Returns:
        The outcomes in the order of ``items``.
    """
    import ray
    from tqdm import tqdm

    sizes = list(sizes) if sizes is not None else [1] * len(items)
    cpus = list(cpus) if cpus is not None else [1.0] * len(items)
    outcomes: list[Any] = [None] * len(items)
    watchdog = None if address else start_watchdog()
    try:
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=local_cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False)
            poke(watchdog)  # list Ray's processes now, not at the next rescan
        try:
            task = ray.remote(max_retries=0)(fn)
            waiting = list(range(len(items)))
            running: dict[Any, int] = {}
            bar = tqdm(total=total if total is not None else initial + sum(sizes), initial=initial, unit=unit,
                       desc=desc, disable=not progress)
            with bar:
                while waiting or running:
                    while waiting and (max_in_flight is None or len(running) < max_in_flight):
                        i = waiting.pop(0)
                        running[task.options(num_cpus=cpus[i]).remote(items[i])] = i
                    ready, _ = ray.wait(list(running), num_returns=1)
                    i = running.pop(ready[0])
                    try:
                        outcomes[i] = ray.get(ready[0])
                    except ray.exceptions.RayError as exc:  # one broken task must not stop the others
                        # a task that raised: its own error; a worker that died: Ray's
                        cause = getattr(exc, "cause", None)
                        outcomes[i] = TaskFailure(cause if isinstance(cause, BaseException) else exc)
                        bar.write(f"{desc}: {names[i]} failed ({outcomes[i].error!r}){on_failure}")
                    bar.update(sizes[i])
                    bar.set_postfix(last=names[i])
        finally:
            ray.shutdown()
    finally:
        stop_watchdog(watchdog)
    return outcomes
