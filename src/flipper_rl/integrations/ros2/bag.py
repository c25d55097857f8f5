"""ROS 2 bags of the deployed path without ROS: record raw sensor messages, read them back, replay a policy.

A bag written here is what the robot's drivers would publish (:data:`TOPICS`), so the same files serve
three ways: an episode of the simulated robot recorded through the
:class:`~flipper_rl.integrations.ros2.recorder.BagRecorder` (a listener of
:class:`~flipper_rl.control.deployed.DeployedController`, :func:`record_episode`), a bag recorded on the
robot with ``ros2 bag record``, and :func:`replay`, which runs :class:`~flipper_rl.deploy.Runtime` over
either offline. Only the ``rosbags`` library is needed (pure Python; rosbag2 version 9, MCAP or sqlite3).

Times: a message's ``stamp_ns`` counts from the episode's start; in the bag the header stamp (and the log
time) is ``start_ns + stamp_ns``, ``start_ns`` by default :data:`DEFAULT_START_NS`, because ROS tools
expect absolute (epoch) times. :func:`read_messages` subtracts the bag's start again (its earliest log
time), so a recorded episode reads back with the very integer stamps it was recorded with.

Intrinsics: a depth message with ``hfov_deg``, ``vfov_deg`` (``cx_px``, ``cy_px`` off the centre) is written
as its Image and a CameraInfo (:mod:`~flipper_rl.integrations.ros2.camera_info`), read back as a part of the
depth message of its camera and stamp (like a command's action and status) that gives it those keys again.
"""

from __future__ import annotations

import heapq
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin
from rosbags.typesys import Stores, get_typestore

from flipper_rl.deploy.messages import NS, Message
from flipper_rl.integrations.ros2.camera_info import CAMERA_INFO, camera_info, depth_keys, intrinsics

IMAGE, IMU, JOINT_STATE, STRING = ("sensor_msgs/msg/Image", "sensor_msgs/msg/Imu", "sensor_msgs/msg/JointState",
                                   "std_msgs/msg/String")
TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
"""Message definitions of ROS 2 Humble (those of every type used here are the same in later releases)."""
DEFAULT_START_NS = 1_700_000_000 * NS
"""Absolute time of an episode's start in a recorded bag: 2023-11-14 22:13:20 UTC, in ns since the epoch."""
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
ENCODINGS = {"16UC1": (np.dtype("<u2"), 0.001), "32FC1": (np.dtype("<f4"), 1.0)}
"""Depth encodings: (pixel dtype, metres per unit): uint16 millimetres or float32 metres."""
JOINTS = ("front_flipper", "rear_flipper")
KINDS = ("imu", "depth", "joints", "command")
SENSOR_KINDS = ("imu", "depth", "joints")
REORDER_WINDOW_NS = NS
"""How late after its header stamp a message may be logged and still be read back in stamp order."""


class Topic(NamedTuple):
    """What a topic carries: the :class:`Message` kind, the ROS type, the header's frame, and for a depth
    topic its camera, for a command topic which part of the command (``command``, ``action``, ``status``),
    ``camera_info`` for a depth camera's intrinsics."""

    kind: str
    msgtype: str
    frame_id: str = ""
    camera: str = ""
    part: str = ""


TOPICS: dict[str, Topic] = {
    # IMU: angular_velocity (rad/s) and linear_acceleration (specific force, m/s^2) in the body frame;
    # orientation_covariance[0] = -1, the ROS convention for "no orientation estimate".
    "/imu/data": Topic("imu", IMU, "base_link"),
    # Depth: z-depth, encoding 16UC1 (uint16 mm, what RealSense drivers publish) or 32FC1 (float32 m), and
    # each camera's intrinsics at the same stamp and frame (camera_info module).
    "/front_camera/depth/image_rect_raw": Topic("depth", IMAGE, "front_camera_depth_optical_frame", camera="front"),
    "/front_camera/depth/camera_info": Topic("depth", CAMERA_INFO, "front_camera_depth_optical_frame",
                                             camera="front", part="camera_info"),
    "/back_camera/depth/image_rect_raw": Topic("depth", IMAGE, "back_camera_depth_optical_frame", camera="back"),
    "/back_camera/depth/camera_info": Topic("depth", CAMERA_INFO, "back_camera_depth_optical_frame",
                                            camera="back", part="camera_info"),
    # Flipper encoders: names JOINTS, position in rad (positive = tip raised); other joints are ignored.
    "/joint_states": Topic("joints", JOINT_STATE),
    # The runtime's output: name = the contract's command names, position = the command (rad; belt m/s) ...
    "/flipper_rl/command": Topic("command", JOINT_STATE, part="command"),
    # ... the env-scale action (-1..1, same names) and the status ("ok", "hold", "safe") at the same stamp.
    "/flipper_rl/action": Topic("command", JOINT_STATE, part="action"),
    "/flipper_rl/status": Topic("command", STRING, part="status"),
}
"""Topic -> what it carries; equal-stamped messages are read back in this order (as the controller emits them)."""
REPLAY_TOPICS = {"/flipper_rl/replay_command": JOINT_STATE, "/flipper_rl/replay_status": STRING}
"""What :func:`replay` adds to its output bag: its commands (as ``/flipper_rl/command``) and statuses."""
_RANK = {topic: i for i, topic in enumerate(TOPICS)}
_DEPTH_TOPIC = {info.camera: topic for topic, info in TOPICS.items() if info.msgtype == IMAGE}
_INFO_TOPIC = {info.camera: topic for topic, info in TOPICS.items() if info.part == "camera_info"}
_OWNER = {_RANK[topic]: _RANK[_DEPTH_TOPIC[info.camera] if info.camera else "/flipper_rl/command"]
          for topic, info in TOPICS.items() if info.part in ("action", "status", "camera_info")}  # part -> message


def _header(stamp_ns: int, frame_id: str):
    t = TYPESTORE.types
    return t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](stamp_ns // NS, stamp_ns % NS), frame_id)


def _joint_state(stamp_ns: int, names, position):
    empty = np.zeros(0)
    return TYPESTORE.types[JOINT_STATE](_header(stamp_ns, ""), [str(n) for n in names],
                                        np.asarray(position, np.float64).ravel(), empty, empty)


def to_ros(message: Message, start_ns: int = DEFAULT_START_NS) -> list[tuple[str, Any]]:
    """The ROS messages of one :class:`Message`: ``(topic, message)`` pairs (three for a command, two for
    a depth image with its fields of view: the Image and its CameraInfo).

    Raises:
        ValueError: An unknown kind, camera or encoding, an image whose dtype does not fit its encoding,
            or bad intrinsics.
    """
    t, d, stamp = TYPESTORE.types, message.data, start_ns + message.stamp_ns
    if message.kind == "depth":
        topic = _DEPTH_TOPIC.get(d["camera"])
        if topic is None or d["encoding"] not in ENCODINGS:
            raise ValueError(f"depth of camera {d['camera']!r}, encoding {d['encoding']!r}; known: "
                             f"{', '.join(_DEPTH_TOPIC)} and {', '.join(ENCODINGS)}")
        dtype, image = ENCODINGS[d["encoding"]][0], np.asarray(d["image"])
        if image.ndim != 2 or image.dtype.kind not in ("f" if dtype.kind == "f" else "ui"):
            raise ValueError(f"a {d['encoding']} image must be 2-D {dtype.name}; got {image.dtype} {image.shape}")
        image = np.ascontiguousarray(image, dtype)  # little-endian rows without padding: step = width * bytes
        (h, w), header = image.shape, _header(stamp, TOPICS[topic].frame_id)
        out = [(topic, t[IMAGE](header, h, w, d["encoding"], 0, w * dtype.itemsize, image.view(np.uint8).ravel()))]
        if "hfov_deg" in d or "vfov_deg" in d:
            out.append((_INFO_TOPIC[d["camera"]], camera_info(t, header, w, h, d)))
        return out
    if message.kind == "imu":
        v3, covariance = t["geometry_msgs/msg/Vector3"], np.zeros(9)
        return [("/imu/data", t[IMU](_header(stamp, "base_link"), t["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
                                     np.array([-1.0, *[0.0] * 8]), v3(*map(float, d["gyro"])), covariance,
                                     v3(*map(float, d["accel"])), covariance))]
    if message.kind == "joints":
        return [("/joint_states", _joint_state(stamp, JOINTS, d["position"]))]
    if message.kind == "command":
        return [("/flipper_rl/command", _joint_state(stamp, d["names"], d["command"])),
                ("/flipper_rl/action", _joint_state(stamp, d["names"], d["action"])),
                ("/flipper_rl/status", t[STRING](str(d["status"])))]
    raise ValueError(f"message kind {message.kind!r}; known: {', '.join(KINDS)}")


def from_ros(topic: str, msg: Any, log_time_ns: int) -> tuple[int, str, dict[str, Any]] | None:
    """One ROS message as ``(absolute stamp ns, kind, data)`` (a command part's data has only that part);
    None for an unknown topic, a joint state without both flipper joints or an unusable camera info
    (uncalibrated, binned). A String has no header: its stamp is its log time. A CameraInfo gives
    ``{"camera", "camera_info": intrinsics(msg)}`` (:mod:`~flipper_rl.integrations.ros2.camera_info`).

    Raises:
        ValueError: A depth image of an unknown encoding.
    """
    info = TOPICS.get(topic)
    if info is None:
        return None
    if info.part == "status":
        return log_time_ns, "command", {"status": msg.data}
    stamp = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
    if info.part == "camera_info":
        found = intrinsics(msg)
        return None if found is None else (stamp, "depth", {"camera": info.camera, "camera_info": found})
    if info.kind == "depth":
        if msg.encoding not in ENCODINGS:
            raise ValueError(f"{topic}: encoding {msg.encoding!r}; readable: {', '.join(ENCODINGS)}")
        dtype = ENCODINGS[msg.encoding][0].newbyteorder(">" if msg.is_bigendian else "<")
        rows = np.asarray(msg.data, np.uint8).reshape(msg.height, msg.step)[:, : msg.width * dtype.itemsize]
        image = np.ascontiguousarray(rows).view(dtype).astype(dtype.newbyteorder("="))
        return stamp, "depth", {"camera": info.camera, "image": image, "encoding": msg.encoding}
    if info.kind == "imu":
        w, a = msg.angular_velocity, msg.linear_acceleration
        return stamp, "imu", {"gyro": np.array([w.x, w.y, w.z]), "accel": np.array([a.x, a.y, a.z])}
    if info.kind == "joints":
        index = {name: i for i, name in enumerate(msg.name) if i < len(msg.position)}
        if not all(j in index for j in JOINTS):  # a publisher of other joints (wheels, seat)
            return None
        return stamp, "joints", {"position": np.array([msg.position[index[j]] for j in JOINTS], np.float64)}
    if info.part == "command":
        return stamp, "command", {"names": tuple(msg.name), "command": np.asarray(msg.position, np.float32)}
    return stamp, "command", {"action": np.asarray(msg.position, np.float32)}


def _pop(heap: list) -> Iterator[tuple[int, str, dict]]:
    stamp, rank, _, (_, kind, data) = heapq.heappop(heap)
    if rank in _OWNER:  # an action, status or camera info without its message: nothing to pair it with
        return
    data = dict(data)
    while heap and heap[0][0] == stamp and _OWNER.get(heap[0][1]) == rank:  # its parts, ranked right after it
        data.update(heapq.heappop(heap)[3][2])
    if kind == "command":
        data.setdefault("action", np.full(len(data["names"]), np.nan, np.float32))
        data.setdefault("status", "")
    if "camera_info" in data:
        data.update(depth_keys(data.pop("camera_info"), data["image"].shape, _INFO_TOPIC[data["camera"]]))
    yield stamp, kind, data


def _entries(reader: Reader, kinds: Collection[str]) -> Iterator[tuple[int, str, dict]]:
    """The bag's messages of ``kinds`` in header-stamp order, from a buffer of :data:`REORDER_WINDOW_NS`
    (a robot's bag is in log-time order, and a camera's frames are logged later after their stamp than IMU
    samples)."""
    connections = [c for c in reader.connections if c.topic in TOPICS and TOPICS[c.topic].kind in kinds]
    for c in connections:
        if c.msgtype != TOPICS[c.topic].msgtype:
            raise ValueError(f"{c.topic} holds {c.msgtype}; it should be {TOPICS[c.topic].msgtype}")
    if not connections:  # reader.messages() without connections would read every topic
        return
    heap: list = []
    for seq, (c, log_ns, raw) in enumerate(reader.messages(connections)):
        entry = from_ros(c.topic, TYPESTORE.deserialize_cdr(raw, c.msgtype), log_ns)
        if entry is not None:
            heapq.heappush(heap, (entry[0], _RANK[c.topic], seq, entry))
        while heap and heap[0][0] <= log_ns - REORDER_WINDOW_NS:
            yield from _pop(heap)
    while heap:
        yield from _pop(heap)


def read_messages(bag_path: Path | str, start_ns: int | None = None, kinds: Collection[str] = KINDS
                  ) -> Iterator[Message]:
    """A bag's messages of :data:`TOPICS` (any storage) in stamp order; other topics are skipped.

    Args:
        bag_path: A rosbag2 directory (or one ``.mcap`` / ``.db3`` file).
        start_ns: The absolute time of stamp 0 (default: the bag's start, its earliest log time: the
            ``start_ns`` of a recorded episode, whose stamps then read back exactly).
        kinds: Read only these kinds (``imu``, ``depth``, ``joints``, ``command``).

    Raises:
        ValueError: An unknown kind, a known topic of another type, a depth encoding other than
            16UC1 / 32FC1, a camera info of another size than its image (on the first ``next``: this is a
            generator).

    Yields:
        :class:`Message`: depth images as (H, W) uint16 (16UC1) or float32 (32FC1), with ``hfov_deg``,
        ``vfov_deg`` (``cx_px``, ``cy_px`` off the centre) where the bag has their CameraInfo; a command with
        ``names``, ``command``, ``action`` (NaN if not in the bag) and ``status`` ("" if not in the bag).
    """
    unknown = sorted(set(kinds) - set(KINDS))
    if unknown:
        raise ValueError(f"unknown message kind(s) {', '.join(unknown)}; known: {', '.join(KINDS)}")
    with Reader(Path(bag_path)) as reader:
        origin = reader.start_time if start_ns is None else start_ns
        for stamp, kind, data in _entries(reader, kinds):
            yield Message(stamp - origin, kind, data)


def message_counts(bag_path: Path | str) -> dict[str, int]:
    """Messages per topic of a bag."""
    with Reader(Path(bag_path)) as reader:
        return {topic: info.msgcount for topic, info in sorted(reader.topics.items())}
