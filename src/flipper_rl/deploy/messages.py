"""Raw sensor and command messages, as a robot's drivers publish them and as bags store them.

The simulation bridge (:mod:`flipper_rl.control.deployed`) emits them, the bag reader
(:mod:`flipper_rl.integrations.ros2`) returns them, and :func:`feed` hands one to a
:class:`~flipper_rl.deploy.Runtime`. numpy only, like the rest of :mod:`flipper_rl.deploy`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from flipper_rl.deploy.runtime import Runtime

NS = 1_000_000_000


@dataclass(frozen=True)
class Message:
    """One raw sensor or command message.

    Attributes:
        stamp_ns: Time since the episode's start (ns). kind: ``"depth"``, ``"imu"``, ``"joints"`` or ``"command"``.
        data: ``depth``: camera ("front"/"back"), image, encoding ("16UC1" mm or "32FC1" m); ``imu``: gyro, accel;
            ``joints``: position (rad, one per flipper servo: front, rear pair); ``command``: names, command, status.
    """

    stamp_ns: int
    kind: str
    data: dict[str, Any]


def feed(runtime: Runtime, message: Message) -> None:
    """Hand one sensor message to the runtime (commands are not inputs)."""
    t, d = message.stamp_ns / NS, message.data
    if message.kind == "depth":
        runtime.depth(d["camera"], d["image"], t)
    elif message.kind == "imu":
        runtime.imu(t, d["gyro"], d["accel"])
    elif message.kind == "joints":
        runtime.joints(t, *(float(a) for a in d["position"]))
