"""An exported policy driving the simulated robot through the on-robot runtime, from raw sensor messages.

:class:`SimSensorBridge` turns the simulation into what a robot's drivers publish: depth images at a
real camera's resolution and units (:class:`~flipper_rl.sim.sensors.RobotCameraSpec`, uint16
millimetres, ray cast at the robot's camera mounts), IMU samples at 400 Hz (at most the physics rate; the
env's noise model, drawn from the bridge's own generator so the env's episode is untouched) and the
flipper encoders. :class:`DeployedController` feeds those messages to a
:class:`~flipper_rl.deploy.Runtime` and drives the env with its commands, so an evaluation through it
measures the whole deployed path; a hold or safe command (``drive`` False) stops the simulated belts
(:class:`~flipper_rl.control.belts.BeltDriver`), as it would the robot's. Every message also goes to
``listeners`` (a bag recorder).

``camera=None`` is the parity mode: the policy's own grid (34 x 34, float metres) and the IMU read at
the control instants (``imu_mode="latest"``), the env's very observations sent as messages; the
episodes then match the torch policy's step for step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from flipper_rl.control.belts import BeltDriver
from flipper_rl.deploy import CameraModel, Runtime, RuntimeConfig, load_contract
from flipper_rl.deploy.messages import NS, Message, feed
from flipper_rl.sim.sensors import DepthCamera, RobotCameraSpec
from flipper_rl.validation import check_number


def camera_model(spec: RobotCameraSpec | None, contract_camera: dict | None = None) -> CameraModel:
    """The runtime's camera model for the bridge's images: ``spec``'s, in uint16 millimetres, or without it
    the policy's grid (``contract_camera``) in metres."""
    if spec is None:
        return CameraModel.policy_grid(contract_camera)
    return CameraModel(spec.width_px, spec.height_px, spec.hfov_deg, spec.vfov_deg, depth_scale_m=0.001)


class SimSensorBridge:
    """The simulated robot's sensors as raw messages (module docstring).

    Args:
        camera: The robot's depth cameras (both alike); None: the policy's grid from the env's observation.
        seed: Seed of the IMU noise.
        imu_hz: The IMU's sample rate (Hz): a sample at each physics step at which a period has passed, so at
            most the physics rate (400 Hz at the env's 2.5 ms step: every step; at 1.25 ms every other one).
    """

    def __init__(self, camera: RobotCameraSpec | None = None, seed: int = 0, imu_hz: float = 400.0) -> None:
        # at most 100 kHz: a period of whole nanoseconds (a far higher rate rounded it to 0 ns, and the sampling
        # loop never ended)
        self.imu_ns = round(NS / check_number("imu_hz", imu_hz, gt=0, le=100_000))
        self.camera = camera
        self.rng = np.random.default_rng(seed)
        self._cams: dict[str, DepthCamera] = {}
        self._model = None
        self.step_ns = self.physics_ns = 0
        self.now_ns = 0
        self.pending: list[Message] = []

    def start(self, env, seed: int) -> None:
        """A new episode of ``env`` (unwrapped, just reset): the first messages at t = 0."""
        self.rng = np.random.default_rng(seed)
        self.step_ns = round(env.control_dt_s * NS)
        self.physics_ns = round(env.physics_dt_s * NS)
        self.now_ns = 0
        self._sub = 0
        self._next_imu_ns = self.imu_ns
        if self.camera is not None and env.model is not self._model:
            self._model = env.model
            self._cams = {side: DepthCamera(env.model, f"{side}_depth", self.camera) for side in ("front", "back")}
        if self._on_physics not in env.physics_hooks:
            env.physics_hooks.append(self._on_physics)
        self.pending = [self._imu(env, 0)]

    def _imu(self, env, stamp_ns: int) -> Message:
        gyro, accel = env.chair.sensors.imu(env.robot.gyro, env.robot.accel, self.rng)
        sample = env.imu.read(gyro, accel, self.rng)
        return Message(stamp_ns, "imu", {"gyro": sample[:3], "accel": sample[3:]})

    def _on_physics(self, env) -> None:
        self._sub += 1
        stamp_ns = self.now_ns + self._sub * self.physics_ns
        if stamp_ns >= self._next_imu_ns:
            self.pending.append(self._imu(env, stamp_ns))
            while self._next_imu_ns <= stamp_ns:
                self._next_imu_ns += self.imu_ns

    def control_instant(self, env, obs: dict, step: int) -> list[Message]:
        """The messages up to control step ``step`` (its depth frames, encoders, the IMU samples since the last).

        A depth message's data also carries its camera's fields of view (``hfov_deg``, ``vfov_deg``; a bag
        writes them as the camera's CameraInfo): the robot camera's, or in parity mode the env's observation
        camera's (the policy's grid).
        """
        self.now_ns = step * self.step_ns
        self._sub = 0
        out, self.pending = self.pending, []
        if self.camera is None:  # parity: the env's own frames and its control-instant IMU reading
            out = [Message(self.now_ns, "imu", {"gyro": env.latest_imu[:3], "accel": env.latest_imu[3:]})]
            frames = {side: (obs[f"{side}_depth"][-1], "32FC1") for side in ("front", "back")}
        else:
            frames = {side: (millimetres(cam.capture(env.data)), "16UC1") for side, cam in self._cams.items()}
        spec = env.camera_spec if self.camera is None else self.camera
        for side, (image, encoding) in frames.items():
            out.append(Message(self.now_ns, "depth", {"camera": side, "image": image, "encoding": encoding,
                                                      "hfov_deg": spec.hfov_deg, "vfov_deg": spec.vfov_deg}))
        out.append(Message(self.now_ns, "joints", {"position": env.robot.flipper_angles_rad.copy()}))
        return out


def millimetres(depth_m: np.ndarray) -> np.ndarray:
    """Depth in metres as a camera's uint16 millimetres (0 stays no reading)."""
    return np.clip(np.rint(depth_m * 1000.0), 0, 65535).astype(np.uint16)


class DeployedController:
    """A controller (``reset(seed)``, ``act(obs, env)``) that drives the env through the runtime.

    Args:
        model_dir: An exported model (``flipper-rl export``).
        camera: The robot's depth cameras to render (None: parity mode, the policy's grid).
        config: The runtime's configuration (parity mode forces ``imu_mode="latest"``).
        listeners: Called with every message, sensor and command, in time order.
    """

    def __init__(self, model_dir, camera: RobotCameraSpec | None = None, config: RuntimeConfig | None = None,
                 listeners: list[Callable[[Message], None]] | None = None) -> None:
        config = config or RuntimeConfig()
        if camera is None:
            config = replace(config, imu_mode="latest")
        contract = load_contract(model_dir)
        cam = camera_model(camera, contract.input("depth")[0]["camera"])
        self.runtime = Runtime(contract, cam, cam, config)
        self.bridge = SimSensorBridge(camera)
        self.listeners = list(listeners or [])
        self.env_kwargs = {k: v for k, v in self.runtime.contract.raw["env_kwargs"].items()
                           if k in ("proprioception", "actions")}
        self.commands: list = []
        self._seed, self._step = 0, 0

    def reset(self, seed: int | None = None) -> None:
        self._seed, self._step = int(seed or 0), -1
        self.runtime.reset()
        self.commands = []

    def act(self, obs, env) -> np.ndarray:
        self._step += 1
        if self._step == 0:
            self.bridge.start(env, self._seed)
        for message in self.bridge.control_instant(env, obs, self._step):
            feed(self.runtime, message)
            self._tell(message)
        command = self.runtime.step(self._step * self.bridge.step_ns / NS)
        self.commands.append(command)
        if self._step == 0:
            self._belts = BeltDriver(env)
        action = np.array(command.action, dtype=np.float32)
        # a hold or safe step stops the belts; the tip-over guard (RuntimeConfig.guard) may scale them
        self._belts.drive(env, command.belt_scale if command.drive else 0.0, action)
        self._tell(Message(self._step * self.bridge.step_ns, "command",
                           {"names": command.names, "command": command.command, "action": command.action,
                            "status": command.status}))
        return action

    def _tell(self, message: Message) -> None:
        for listener in self.listeners:
            listener(message)


def is_exported(path) -> bool:
    """Whether ``path`` is an exported model directory (``flipper-rl export``: it holds ``contract.json``)."""
    return (Path(path) / "contract.json").is_file()


NATIVE_SUFFIX = "+native"
"""An exported model's name with this suffix (``exported/m+native``) runs through the runtime on the robot's
own sensors (:class:`~flipper_rl.sim.sensors.RobotCameraSpec`: 424 x 240 uint16 mm depth, the IMU at
400 Hz), not in parity mode."""


def deployed_factory(model_dir, robot: str | None = None, allow_robot_mismatch: bool = False,
                     robot_map: str | None = None, camera: RobotCameraSpec | None = None):
    """(controller factory from a seed, env kwargs it needs) of an exported model, driving the env
    through :class:`DeployedController`, in parity mode or, with ``camera``, on native images; as
    ``controller_factory`` for a checkpoint, the robot is the contract's when ``robot`` is None, and another
    robot is refused unless allowed (``robot_map``: the map file of a URDF ``robot``).

    Raises:
        ContractError: ``model_dir`` is not a model directory the runtime can use.
        ValueError: The model was exported for another robot than ``robot`` (one line, naming both).
    """
    from flipper_rl.sim.robot_description import load_robot

    controller = DeployedController(model_dir, camera=camera)
    contract = controller.runtime.contract.raw["robot"]
    needs = dict(controller.env_kwargs)
    if robot is None and contract["name"] != "b-free":
        needs["robot"] = robot = contract["name"]
    if load_robot(robot, robot_map).fingerprint() != contract["fingerprint"] and not allow_robot_mismatch:
        raise ValueError(f"{str(model_dir)!r} was exported for robot {contract['name']!r}, not {robot!r}; pass "
                         "--allow-robot-mismatch to run it anyway")
    return (lambda seed: controller), needs
