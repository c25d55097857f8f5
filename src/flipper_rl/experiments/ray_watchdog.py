"""The watchdog of a local Ray: a process that ends Ray's processes with the driver of a sweep or a matrix.

Ray fate-shares only the processes the driver starts itself; :func:`start_watchdog` starts a
process that, once the driver ends however it ends, kills the rest (:func:`_watch_ray`).
"""

from __future__ import annotations

import inspect
import os
import subprocess
import sys
import textwrap


def _proc_table() -> dict[int, tuple[int, int, bool, int]]:
    """pid -> (parent pid, start time, whether it has exited, session id) of every process, from Linux's
    /proc.

    Self-contained (the watchdog runs its source alone, without this package).
    """
    import os

    table = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as f:
                stat = f.read()
        except OSError:  # it exited since the listing
            continue
        fields = stat[stat.rindex(b")") + 2:].split()  # after the command name, which may hold spaces
        table[int(name)] = (int(fields[1]), int(fields[19]), fields[0] in (b"Z", b"X"), int(fields[3]))
    return table


def _cmdline(pid: int) -> bytes | None:
    """A process's command line (NUL-separated), None once it has exited. Self-contained."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read()
    except OSError:  # it exited since the listing
        return None


def _watch_ray(ray_dir: str, rescan_s: float = 1.0) -> None:
    """The watchdog: once its parent (the driver) ends, however it ends, SIGKILL at once every Ray
    process the driver started after it (one whose command line runs a file of ``ray_dir``, Ray's
    package), and their descendants. At once: a worker left to end on its own finishes the task it
    holds and writes its result (a matrix's next chunk, a run's checkpoint) after the driver is gone.

    Ray fate-shares only the processes the driver starts itself (the raylet, the GCS, ... get
    ``PR_SET_PDEATHSIG``); the raylet's agents (``DashboardAgent``, ``RuntimeEnvAgent``) outlive a
    driver killed with SIGKILL: they see the raylet die, then block about a minute reporting it to
    the GCS that died with it. The watchdog keeps the pid and start time (a reused pid is not the
    same process) of each, rescanning every ``rescan_s`` and whenever the driver writes to its
    stdin; the driver's end is the end of that stdin (the kernel closes the driver's end of the
    pipe however the driver ends), or the driver's pid gone at a rescan. It writes one line once
    it has listed the driver's children from before Ray. At the end it also takes the processes of the
    driver's terminal session started after it whose command line Ray has renamed (``ray::...``) and
    whose parent is no Ray process: agents a busy raylet started since the last rescan, orphaned when
    it died. Self-contained (its source runs alone,
    without this package).
    """
    import os
    import re
    import select
    import signal
    import sys

    me, driver = os.getpid(), os.getppid()
    table = _proc_table()
    driver_start, driver_session = table[driver][1], table[driver][3]
    before = {pid for pid, (ppid, _, _, _) in table.items() if ppid == driver and pid != me}
    sys.stdout.write("watching\n")
    sys.stdout.flush()
    watched: dict[int, int] = {}
    others: set[tuple[int, int]] = set()  # (pid, start) of the driver's children that are not Ray's
    # The Ray session this driver started (its directory names the driver's pid): a process of it that
    # the last rescan missed (started within rescan_s of the driver's death) is found by it at the end.
    session = re.compile(rb"/session_[0-9_-]+")
    sessions: set[bytes] = set()
    while True:
        table = _proc_table()
        alive = {pid: start for pid, (_, start, ended, _) in table.items() if not ended}
        watched = {pid: start for pid, start in watched.items() if alive.get(pid) == start}
        for pid, (ppid, start, _, _) in table.items():
            new_child = ppid == driver and pid != me and pid not in before and pid not in watched
            if not new_child or pid not in alive or (pid, start) in others:
                continue
            cmdline = _cmdline(pid)
            if cmdline is None:
                continue
            if ray_dir.encode() in cmdline:
                watched[pid] = start
                sessions.update(session.findall(cmdline))
            else:
                others.add((pid, start))
        grew = True
        while grew:  # descendants of the watched ones, however deep
            new = {pid: alive[pid] for pid, (ppid, _, _, _) in table.items() if ppid in watched and pid in alive}
            grew = bool(new.keys() - watched.keys())
            watched.update(new)
        if alive.get(driver) != driver_start:
            break
        readable, _, _ = select.select([sys.stdin], [], [], rescan_s)
        if readable and not os.read(sys.stdin.fileno(), 1024):
            break
    table = _proc_table()
    for pid, (ppid, start, ended, sid) in table.items():
        cmdline = None if ended or pid == me or pid in watched else _cmdline(pid)
        if cmdline is None:
            continue
        if ray_dir.encode() in cmdline and sessions & set(session.findall(cmdline)):
            watched[pid] = start
        elif cmdline.startswith(b"ray::") and sid == driver_session and start >= driver_start:
            # an agent the raylet started since the last rescan, orphaned by the raylet's death and
            # already renamed (``ray::DashboardAgent``: no path, no session left in its command line);
            # one whose parent is a live Ray process belongs to another Ray of this terminal session
            parent = _cmdline(ppid) or b""
            if ray_dir.encode() not in parent and not parent.startswith(b"ray::"):
                watched[pid] = start
    for pid, start in watched.items():
        if _proc_table().get(pid, (0, None, True, 0))[1:3] == (start, False):  # not a reused pid, not ended
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:  # it ended meanwhile
                pass


def start_watchdog() -> subprocess.Popen | None:
    """Start :func:`_watch_ray` in a process of its own session (signals sent to the driver's process
    group or session do not reach it), once it has listed the driver's children; None off Linux
    (Ray's own fate-sharing is Linux-only too) or without the package's source."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        source = "\n\n".join(textwrap.dedent(inspect.getsource(f)) for f in (_proc_table, _cmdline, _watch_ray))
    except OSError:  # no source files (a frozen install)
        return None
    import ray

    code = f"{source}\n\n_watch_ray({os.path.dirname(ray.__file__)!r})\n"
    watchdog = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                start_new_session=True)
    if not watchdog.stdout.readline():  # it failed to start: the sweep runs, as before, without it
        stop_watchdog(watchdog)
        return None
    return watchdog


def poke(watchdog: subprocess.Popen | None) -> None:
    """Make the watchdog rescan the processes now."""
    if watchdog is not None:
        try:
            watchdog.stdin.write(b"\n")
            watchdog.stdin.flush()
        except OSError:  # it has died: the sweep goes on without it, as it would off Linux
            pass


def stop_watchdog(watchdog: subprocess.Popen | None) -> None:
    """End the watchdog as a driver's death would: it kills what is left of the local Ray, and exits."""
    if watchdog is None:
        return
    try:
        watchdog.stdin.close()
    except OSError:  # it has died already
        pass
    try:
        watchdog.wait(timeout=30)
    except subprocess.TimeoutExpired:
        watchdog.kill()
        watchdog.wait()
    watchdog.stdout.close()
