"""Replaying an exported policy over a bag, and recording a simulated episode as one.

:func:`replay` runs :class:`~flipper_rl.deploy.Runtime` over a bag's sensor messages (a simulated
episode's or a real robot's), stepping every control period from the first depth frame;
:func:`record_episode` drives the simulated robot through the runtime and writes what its sensors and
the runtime said as a bag (:class:`~flipper_rl.integrations.ros2.bag.BagRecorder`).
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader

from flipper_rl.deploy import CameraModel, Command, Runtime, RuntimeConfig, load_contract
from flipper_rl.deploy.messages import NS, Message, feed
from flipper_rl.integrations.ros2.bag import (
    _DEPTH_TOPIC,
    _INFO_TOPIC,
    DEFAULT_START_NS,
    ENCODINGS,
    REPLAY_TOPICS,
    SENSOR_KINDS,
    STRING,
    TOPICS,
    TYPESTORE,
    _entries,
    _joint_state,
)
from flipper_rl.integrations.ros2.camera_info import CAMERA_INFO, camera_model, intrinsics, unusable
from flipper_rl.integrations.ros2.recorder import BagRecorder, check_new_bag

ROBOT_CAMERA = "default"
"""``camera`` of :func:`record_episode` meaning :class:`~flipper_rl.sim.sensors.RobotCameraSpec`'s defaults:
424 x 240 px, 87 x 58 deg (a RealSense D435's depth mode)."""


POLICY_GRID = "the policy's grid"
"""Source of a camera model (:func:`bag_cameras`) taken from the contract: images on the policy's own grid."""


def _camera_for(side: str, first: tuple[int, int, str] | None, info: dict | str | None, target: dict,
                camera: CameraModel | None, fov_deg: tuple[float, float] | None, bag: Path
                ) -> tuple[CameraModel | None, str]:
    if first is None:  # no image of this camera: the runtime reports it stale at every step
        return camera, "no image"
    w, h, encoding = first
    if camera is not None:
        if (camera.width_px, camera.height_px) != (w, h):
            raise ValueError(f"{bag}: {side} depth images are {w} x {h} px; the camera model is "
                             f"{camera.width_px} x {camera.height_px}")
        return camera, "camera"
    scale = ENCODINGS[encoding][1]
    if fov_deg is not None:
        return CameraModel(w, h, fov_deg[0], fov_deg[1], depth_scale_m=scale), "fov_deg"
    if isinstance(info, dict):
        if (info["width_px"], info["height_px"]) != (w, h):
            raise ValueError(f"{bag}: {_INFO_TOPIC[side]} is for {info['width_px']} x {info['height_px']} px, the "
                             f"images are {w} x {h}: give the camera's field of view (--hfov-deg/--vfov-deg)")
        return camera_model(info, scale), _INFO_TOPIC[side]
    if (w, h) != (target["width_px"], target["height_px"]):
        raise ValueError(f"{bag}: {side} depth images are {w} x {h} px, not the policy's {target['width_px']} x "
                         f"{target['height_px']} grid, and {_INFO_TOPIC[side]} is {info or 'not in the bag'}: "
                         "give the camera's field of view (fov_deg=(h, v) or a CameraModel; --hfov-deg/--vfov-deg)")
    return CameraModel.policy_grid(target, scale), POLICY_GRID


def _firsts(reader: Reader) -> tuple[dict[str, tuple[int, int, str]], dict[str, dict | str]]:
    """(width, height, encoding) of each camera's first image, and the intrinsics of its first CameraInfo
    (or why it has none): what the runtime's camera models need."""
    images, infos = {}, {}
    for c in reader.connections:
        info = TOPICS.get(c.topic)
        if info is None or info.kind != "depth" or c.msgtype != info.msgtype:
            continue
        for _, _, raw in reader.messages([c]):
            msg = TYPESTORE.deserialize_cdr(raw, c.msgtype)
            if c.msgtype == CAMERA_INFO:
                infos[info.camera] = intrinsics(msg) or unusable(msg)
            elif msg.encoding not in ENCODINGS:
                raise ValueError(f"{c.topic}: encoding {msg.encoding!r}; readable: {', '.join(ENCODINGS)}")
            else:
                images[info.camera] = (msg.width, msg.height, msg.encoding)
            break
    return images, infos


def _on_grid(model: CameraModel, target: dict) -> bool:
    """The policy's own camera (the parity recording's images)."""
    return ((model.width_px, model.height_px, model.cx_px, model.cy_px) == (target["width_px"], target["height_px"],
                                                                             None, None)
            and abs(model.hfov_deg - target["hfov_deg"]) < 1e-9 and abs(model.vfov_deg - target["vfov_deg"]) < 1e-9)


def _cameras(reader: Reader, bag: Path, contract, camera: CameraModel | None, fov_deg: tuple[float, float] | None
             ) -> dict[str, tuple[CameraModel | None, str]]:
    if camera is not None and fov_deg is not None:
        raise ValueError("give camera or fov_deg, not both")
    images, infos = _firsts(reader)
    if not images:
        raise ValueError(f"{bag}: no depth image on {' or '.join(_DEPTH_TOPIC.values())}")
    targets = {i["name"].split("_")[0]: i["camera"] for i in contract.input("depth")}
    return {s: _camera_for(s, images.get(s), infos.get(s), t, camera, fov_deg, bag) for s, t in targets.items()}


def bag_cameras(bag_path: Path | str, model_dir: Path | str, camera: CameraModel | None = None,
                fov_deg: tuple[float, float] | None = None) -> dict[str, tuple[CameraModel | None, str]]:
    """The camera models :func:`replay` would use, with where each came from: per camera of the policy,
    ``(model, source)``, the source ``"camera"``, ``"fov_deg"``, a ``camera_info`` topic, :data:`POLICY_GRID`
    or ``"no image"`` (model None, or ``camera``). Raises as :func:`replay`."""
    with Reader(Path(bag_path)) as reader:
        return _cameras(reader, Path(bag_path), load_contract(model_dir), camera, fov_deg)


def replay(bag_path: Path | str, model_dir: Path | str, out_path: Path | str | None = None,
           camera: CameraModel | None = None, fov_deg: tuple[float, float] | None = None,
           config: RuntimeConfig | None = None, storage: str = "mcap") -> list[Command]:
    """Run an exported policy's :class:`~flipper_rl.deploy.Runtime` over a bag's sensor messages.

    A step every ``contract.control_period_s`` from the first depth image's stamp to the last sensor
    message's; before each, every sensor message stamped at or before it is fed (integer ns compared).

    Args:
        bag_path: The bag to replay.
        model_dir: An exported model (``flipper-rl export``).
        out_path: Write a new bag there: the input's messages and :data:`REPLAY_TOPICS`.
        camera: Both cameras' model (size as the bag's images). None: from the bag's image size and
            encoding, with ``fov_deg``, else each camera's first CameraInfo (fields of view from ``fx``,
            ``fy``; the principal point where more than 0.5 px off the centre), else the policy's own
            camera when the images are on its grid (:func:`bag_cameras` says which).
        fov_deg: The cameras' (horizontal, vertical) field of view in degrees (over a CameraInfo).
        config: The runtime's configuration (default: that of :class:`DeployedController`: IMU
            ``"latest"`` for images of the policy's own camera, the parity recording; else the defaults).
        storage: The output bag's storage, ``"mcap"`` or ``"sqlite3"``.

    Returns:
        The runtime's command of each step (``stamp_s`` from the bag's start).

    Raises:
        ValueError: The bag has no depth image, images that need a field of view (off the policy's grid,
            no CameraInfo) or do not match ``camera`` or their CameraInfo, or ``out_path`` exists.
            FileNotFoundError: no bag there. StorageError: ``out_path`` names no folder, lies under a file,
            or the OS will not write it (checked before the replay).
        ContractError: ``model_dir`` is not an exported model.
    """
    bag_path = Path(bag_path)
    if out_path is not None:
        check_new_bag(out_path)
    contract = load_contract(model_dir)
    targets = {i["name"].split("_")[0]: i["camera"] for i in contract.input("depth")}
    with Reader(bag_path) as reader:
        models = {s: m for s, (m, _) in _cameras(reader, bag_path, contract, camera, fov_deg).items()}
        if config is None:
            on_grid = camera is None and fov_deg is None and all(
                _on_grid(m, targets[s]) for s, m in models.items() if m is not None)
            config = RuntimeConfig(imu_mode="latest") if on_grid else RuntimeConfig()
        runtime = Runtime(model_dir, models.get("front"), models.get("back"), config)
        period_ns = round(contract.control_period_s * NS)
        origin, steps_ns, commands = reader.start_time, [], []
        next_ns = last_ns = None
        for stamp, kind, data in _entries(reader, SENSOR_KINDS):
            message = Message(stamp - origin, kind, data)
            if next_ns is not None:
                while message.stamp_ns > next_ns:
                    commands.append(runtime.step(next_ns / NS))
                    steps_ns.append(next_ns)
                    next_ns += period_ns
            elif kind == "depth":
                next_ns = message.stamp_ns
            if kind != "depth" or data["camera"] in targets:
                feed(runtime, message)
            last_ns = message.stamp_ns
        while next_ns is not None and next_ns <= last_ns:
            commands.append(runtime.step(next_ns / NS))
            steps_ns.append(next_ns)
            next_ns += period_ns
        if out_path is not None:
            _write_replay(reader, Path(out_path), storage, [origin + s for s in steps_ns], commands)
    return commands


def _write_replay(reader: Reader, out_path: Path, storage: str, stamps_ns: list[int], commands: list[Command]
                  ) -> None:
    """The input's messages as they are (any topic and type) and the replay's, merged in log-time order."""
    extra = []
    for stamp, c in zip(stamps_ns, commands, strict=True):
        extra += [(stamp, "/flipper_rl/replay_command", _joint_state(stamp, c.names, c.command)),
                  (stamp, "/flipper_rl/replay_status", TYPESTORE.types[STRING](c.status))]
    with BagRecorder(out_path, storage) as out:
        for c in reader.connections:
            if c.topic in REPLAY_TOPICS:  # an earlier replay's: replaced by this one
                continue
            if not (c.msgdef.data and c.digest) and c.msgtype not in TYPESTORE.types:
                continue  # no definition to write it with
            out.add_copy(c)
        i = 0
        for c, log_ns, raw in reader.messages():
            while i < len(extra) and extra[i][0] < log_ns:  # after the sensor messages of its instant
                out.write(*extra[i][1:], extra[i][0])
                i += 1
            out.copy(c, log_ns, raw)
        for stamp, topic, msg in extra[i:]:
            out.write(topic, msg, stamp)


def compare_commands(recorded: list[Message], replayed: list[Command]) -> dict[str, Any]:
    """Recorded command messages against replayed commands of the same stamps: ``matched`` (how many
    stamps both have), ``max_abs_diff`` (over their commands; None if none matched), ``status_mismatches``."""
    by_stamp = {m.stamp_ns: m for m in recorded if m.kind == "command"}
    pairs = [(by_stamp[round(c.stamp_s * NS)], c) for c in replayed if round(c.stamp_s * NS) in by_stamp]
    diffs = [float(np.max(np.abs(np.asarray(m.data["command"], np.float64) - c.command), initial=0.0))
             for m, c in pairs]
    return {"matched": len(pairs), "max_abs_diff": max(diffs) if diffs else None,
            "status_mismatches": sum(m.data["status"] != c.status for m, c in pairs)}


def record_episode(model_dir: Path | str, out_path: Path | str, terrain: Any = "standard", seed: int = 0,
                   camera: Any = ROBOT_CAMERA, env_kwargs: dict | None = None,
                   storage: str = "mcap", start_ns: int = DEFAULT_START_NS, listeners: Collection = ()):
    """Record one episode of an exported policy driving the simulated robot into a bag.

    Args:
        model_dir: An exported model (``flipper-rl export``).
        out_path: The bag directory to create.
        terrain: A terrain name (``flipper-rl terrains``) or spec: the env's ``terrain``.
        seed: The episode's seed.
        camera: The robot's depth cameras, a :class:`~flipper_rl.sim.sensors.RobotCameraSpec`
            (:data:`ROBOT_CAMERA`: its defaults; None: the policy's grid, the parity mode).
        env_kwargs: More ``gymnasium.make`` arguments (``max_episode_steps=12`` cuts the episode short);
            the model's own (proprioception, actions) take precedence.
        storage: ``"mcap"`` or ``"sqlite3"``. start_ns: Absolute time of the episode's start.
        listeners: More listeners of every message (called after the recorder).

    Returns:
        ``(EpisodeResult, the controller's commands)``.

    Raises:
        ValueError: ``out_path`` exists. ContractError: ``model_dir`` is not an exported model.
        StorageError: ``out_path`` names no folder, lies under a file, or the OS will not write it.
    """
    import gymnasium as gym

    import flipper_rl
    from flipper_rl.control.deployed import DeployedController
    from flipper_rl.control.evaluation import run_episode
    from flipper_rl.sim.sensors import RobotCameraSpec
    from flipper_rl.sim.terrain.catalogue import TERRAINS, env_id_for

    if camera == ROBOT_CAMERA:
        camera = RobotCameraSpec()
    check_new_bag(out_path)  # before the model and env are built
    controller = DeployedController(model_dir, camera, listeners=list(listeners))
    env_id = env_id_for(terrain) if isinstance(terrain, str) and terrain in TERRAINS else flipper_rl.ENV_ID
    robot = controller.runtime.contract.raw.get("robot", {}).get("name")  # the robot the policy was exported for
    env = gym.make(env_id, **{"terrain": terrain, **({"robot": robot} if robot else {}), **(env_kwargs or {}),
                              **controller.env_kwargs})
    try:
        with BagRecorder(out_path, storage, start_ns) as recorder:
            controller.listeners.insert(0, recorder)
            result = run_episode(env, controller, seed)
    finally:
        env.close()
    return result, controller.commands
