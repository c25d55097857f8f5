"""Writing a bag: :class:`BagRecorder`, through the package's one writing path (:mod:`flipper_rl.storage`).

:func:`check_new_bag` refuses, before anything is written, a bag folder that exists, names no folder or lies
under a file; every write of the bag then goes through :func:`flipper_rl.storage.writing`, so a folder the OS
will not make (``/proc``, no permission, a full disk) is one :class:`~flipper_rl.storage.StorageError` line
naming the bag and the reason. The topics and their ROS messages are :mod:`~flipper_rl.integrations.ros2.bag`'s.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Writer

from flipper_rl.deploy.messages import Message
from flipper_rl.integrations.ros2.bag import DEFAULT_START_NS, REPLAY_TOPICS, STORAGES, TOPICS, TYPESTORE, to_ros
from flipper_rl.storage import check_output_dir, writing


def check_new_bag(path: Path | str) -> Path:
    """``path`` as a new bag directory, checked before anything is written (the OS asked to make it, then
    it is removed again: :func:`flipper_rl.storage.check_output_dir`).

    Raises:
        StorageError: ``path`` names no folder, lies under a file, or the OS will not make it.
        ValueError: ``path`` exists.
    """
    path = check_output_dir(path, "bag", probe=True)
    if path.exists():
        raise ValueError(f"{path} exists already: a bag is written to a new directory (remove it or pick another)")
    return path



class BagRecorder:
    """A listener (``recorder(message)``) that writes every :class:`Message` into a new rosbag2 directory.

    Use it as a context manager or call :meth:`close`: the bag is readable only once closed.

    Args:
        path: The bag directory to create.
        storage: ``"mcap"`` (default) or ``"sqlite3"``.
        start_ns: Absolute time of stamp 0 (module docstring).

    Raises:
        ValueError: ``path`` exists, or an unknown storage. StorageError: ``path`` names no folder, or the
            OS refuses a write (this and every later one), naming ``path`` and the reason.
    """

    def __init__(self, path: Path | str, storage: str = "mcap", start_ns: int = DEFAULT_START_NS) -> None:
        if storage not in STORAGES:
            raise ValueError(f"storage {storage!r}; allowed: {', '.join(STORAGES)}")
        self.path = check_new_bag(path)
        self.start_ns = int(start_ns)
        self.counts: Counter[str] = Counter()
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        with writing(self.path, "bag"):
            self._writer.open()
        self._connections: dict[str, Any] = {}
        self._copies: dict[int, Any] = {}

    def write(self, topic: str, msg: Any, log_time_ns: int) -> None:
        """Write one ROS message (its type from :data:`TOPICS` or :data:`REPLAY_TOPICS`)."""
        with writing(self.path, "bag"):
            if topic not in self._connections:
                msgtype = TOPICS[topic].msgtype if topic in TOPICS else REPLAY_TOPICS[topic]
                self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            self._writer.write(self._connections[topic], log_time_ns, TYPESTORE.serialize_cdr(msg, msg.__msgtype__))
        self.counts[topic] += 1

    def add_copy(self, connection) -> None:
        """Take the topic of another bag's ``connection`` (its type, definition and QoS) for :meth:`copy`."""
        has_def = connection.msgdef.data and connection.digest
        with writing(self.path, "bag"):
            self._copies[connection.id] = self._writer.add_connection(
                connection.topic, connection.msgtype, typestore=TYPESTORE,
                msgdef=connection.msgdef.data if has_def else None, rihs01=connection.digest if has_def else None,
                serialization_format=connection.ext.serialization_format,
                offered_qos_profiles=connection.ext.offered_qos_profiles)

    def copy(self, connection, log_time_ns: int, raw: bytes) -> bool:
        """Write a message of another bag as it is (serialized); False for a connection not added."""
        if connection.id not in self._copies:
            return False
        with writing(self.path, "bag"):
            self._writer.write(self._copies[connection.id], log_time_ns, raw)
        self.counts[connection.topic] += 1
        return True

    def __call__(self, message: Message) -> None:
        for topic, msg in to_ros(message, self.start_ns):
            self.write(topic, msg, self.start_ns + message.stamp_ns)  # log time = stamp: replays see no latency

    def close(self) -> None:
        """Finish the bag (write its index and metadata); a second call does nothing."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            with writing(self.path, "bag"):
                writer.close()

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()  # also after an error: a partial bag shows what led to it
