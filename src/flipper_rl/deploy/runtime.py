"""The on-robot runtime: raw sensor messages in, flipper commands out, with numpy and ONNX Runtime only.

Feed it what the robot's drivers publish, in any order and at any rate, then call :meth:`Runtime.step`
once per control period (``contract.control_period_s``, 0.25 s)::

    rt = Runtime("exported/pretrained", front_camera=CameraModel(424, 240, 87, 58, depth_scale_m=0.001))
    rt.depth("front", image_uint16_mm, stamp_s); rt.depth("back", ...)
    rt.imu(stamp_s, gyro_rad_s, accel_mps2)          # every IMU sample
    rt.joints(stamp_s, front_rad, rear_rad)          # flipper encoders, one angle per servo
    cmd = rt.step(now_s)                              # cmd.command: radians (and m/s), cmd.status

It keeps the frame stacks (4 frames, one per control step, the first one repeated at an episode's
start, as in training), the IMU readings (:mod:`flipper_rl.deploy.imu`), the previous action
(the proprioception's second half), a recurrent policy's LSTM state and a discrete policy's targets.

Faults (docs/deploy.md, "Fault semantics", clauses F1-F9, each with its test; :class:`RuntimeConfig`):
a bad or stale input makes the step a *hold* (the last command, the network not run); faults lasting
``safe_after_s`` make it *safe* (flippers held, belts stopped), latched until :meth:`Runtime.reset`.
"""

from __future__ import annotations

import numpy as np
import onnxruntime as ort

from flipper_rl.deploy import inputs
from flipper_rl.deploy.camera import CameraModel, DepthResampler
from flipper_rl.deploy.contract import Contract, load_contract
from flipper_rl.deploy.imu import ImuAverager
from flipper_rl.deploy.runtime_edge import RuntimeEdge
from flipper_rl.deploy.runtime_guard import guarded, make_guard
from flipper_rl.deploy.runtime_types import JOINT_RANGE_RAD, STATUSES, Command, RuntimeConfig
from flipper_rl.validation import check_choice

__all__ = ["JOINT_RANGE_RAD", "STATUSES", "Command", "Runtime", "RuntimeConfig"]

class Runtime:
    """An exported policy on raw sensor messages (module docstring).

    Args:
        model_dir: A directory written by ``flipper-rl export`` (or its already loaded :class:`Contract`).
        front_camera, back_camera: The robot's depth cameras; None: images already on the policy's grid
            (float metres).
        config: Fault handling and the IMU mode.

    Raises:
        ContractError: The directory is not an exported model.
    """

    def __init__(self, model_dir, front_camera: CameraModel | None = None, back_camera: CameraModel | None = None,
                 config: RuntimeConfig | None = None) -> None:
        self.contract: Contract = model_dir if isinstance(model_dir, Contract) else load_contract(model_dir)
        self.config = config or RuntimeConfig()
        options = ort.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = self.config.threads
        self.session = ort.InferenceSession(str(self.contract.model_path), options, providers=["CPUExecutionProvider"])
        self._outputs = [o.name for o in self.session.get_outputs()]
        raw = self.contract.raw
        self._depth = {i["name"].split("_")[0]: i for i in self.contract.input("depth")}
        self._resamplers = {}
        for side, cam in (("front", front_camera), ("back", back_camera)):
            if side in self._depth:
                target = self._depth[side]["camera"]
                model = cam or CameraModel.policy_grid(target)
                self._resamplers[side] = DepthResampler(model, target)
        self.frames = {side: int(i["camera"]["frames"]) for side, i in self._depth.items()}
        imu = self.contract.input("imu")
        self._imu_frames = int(imu[0]["averaging"]["readings"]) if imu else 0
        self._imu_limit = np.array([imu[0]["saturation"]["gyro_rad_s"]] * 3 + [imu[0]["saturation"]["accel_mps2"]] * 3,
                                   np.float32) if imu else None
        proprio = self.contract.input("proprio")
        self._angle_scale = float(proprio[0]["angle_scale_rad"]) if proprio else np.pi / 2
        if self.contract.kind == "q":
            d = raw["discrete"]
            self._moves, self._step_rad, self._limit_rad = np.asarray(d["moves"], float), d["step_rad"], d["limit_rad"]
            self._scale, self._offset = np.full(2, self._limit_rad, np.float32), np.zeros(2, np.float32)
        else:
            comps = raw["outputs"][1]["components"]
            self._scale = np.array([c["scale"] for c in comps], np.float32)
            self._offset = np.array([c["offset"] for c in comps], np.float32)
        self._n_act = len(self._scale)
        self._state_shapes = [(s["input"], s["output"], s["shape"][1]) for s in raw.get("state", [])]
        self.limits = inputs.flipper_limits(self.contract)
        self.n_flippers = len(self.limits[0])  # the flipper servos the command starts with (2 pairs, 4 flippers)
        inputs.check_within_limits("safe_flippers_rad", self.config.safe_flippers_rad, self.limits)
        self.imu_gate = inputs.ImuGate(ImuAverager(self.config.imu_mode))
        self.imu_averager = self.imu_gate.averager
        self._cameras = {side: inputs.Channel(f"{side} depth") for side in self._resamplers}
        self._encoders = inputs.Channel("flipper encoders")
        self._refused = 0
        self._guard = make_guard(self.contract, self.config.guard, self.limits, self.n_flippers)
        self._edge = None if self.config.edge is None else RuntimeEdge(self.contract, self.config.edge)
        self.reset()

    @property
    def rejected(self) -> dict[str, int]:
        """Inputs rejected since the runtime was made, per sensor, and refused steps (``"step"``)."""
        return {**{side: c.rejected for side, c in self._cameras.items()}, "joints": self._encoders.rejected,
                "imu": self.imu_gate.rejected, "step": self._refused}

    # --- messages --------------------------------------------------------------------------------
    def reset(self) -> None:
        """A new episode: empty stacks, zero memory and previous action, the safe latch released."""
        for channel in (*self._cameras.values(), self._encoders):
            channel.reset()
        self._stacks: dict[str, np.ndarray] = {}
        self._imu_stack: np.ndarray | None = None
        self._prev_action = np.zeros(self._n_act, np.float32)
        self._last: Command | None = None
        self._last_step_s: float | None = None
        self._fault_since: float | None = None
        self._safe = False
        self._state = {i: np.zeros((1, n), np.float32) for i, _, n in self._state_shapes}
        self._targets = np.zeros(2)
        self.imu_gate.reset()
        if self._guard is not None:
            self._guard.reset()
        if self._edge is not None:
            self._edge.reset()

    def depth(self, camera: str, image, stamp_s: float) -> bool:
        """A depth image of camera ``"front"`` or ``"back"`` at the robot camera's resolution and units;
        False if rejected (a stamp that is not finite). A blind frame is taken (clause F5).

        Raises:
            ValueError: Another camera name, or an image of another shape than its camera model.
        """
        check_choice("camera", camera, tuple(self._resamplers))
        frame = self._resamplers[camera](image)
        return self._cameras[camera].offer(float(stamp_s), frame, inputs.sighted(frame, self.config.blind_fraction))

    def imu(self, stamp_s: float, gyro_rad_s, accel_mps2) -> bool:
        """One IMU sample (body frame, contract axes); False if rejected (NaN, inf, out of order)."""
        return self.imu_gate.add(float(stamp_s), gyro_rad_s, accel_mps2)

    def joints(self, stamp_s: float, *angles_rad: float) -> bool:
        """The flipper encoders, an angle per servo in the command's order (rad, + = tip raised); False if rejected
        (not finite, outside the flipper limits by more than ``encoder_margin_rad``, not one per servo)."""
        angles = np.array(angles_rad, np.float64)
        why = inputs.encoder_problem(angles, self.limits, self.config.encoder_margin_rad)
        return self._encoders.reject(why) if why else self._encoders.offer(float(stamp_s), angles)

    # --- the control step ------------------------------------------------------------------------
    def step(self, stamp_s: float) -> Command:
        """The command for time ``stamp_s`` from what has arrived up to it (docs/deploy.md, F1-F9)."""
        t = float(stamp_s)
        refused = inputs.step_time_problem(t, self._last_step_s)
        if refused is not None:
            return self._refuse(t, refused)
        cfg = self.config
        faults = []
        for channel in self._cameras.values():
            problem = channel.take(t, cfg.future_tolerance_s, cfg.depth_timeout_s)
            faults.append(problem or channel.blind_problem(t, cfg.blind_timeout_s))
        imu = None
        if self._imu_frames:
            imu, problem = self.imu_gate.take(self._last_step_s, t, cfg.future_tolerance_s, cfg.imu_timeout_s)
            faults.append(problem)
        faults.append(self._encoders.take(t, cfg.future_tolerance_s, cfg.joints_timeout_s))
        faults = [f for f in faults if f]
        self._last_step_s = t
        if not faults and not self._safe:
            command = self._act(t, imu)
            if command is not None and self._edge is not None:
                frame = self._cameras["front"].valid[1]
                command = self._edge.apply(command, frame, imu, self._action_of, self._offset + self._scale)
            if command is not None and self._guard is not None:
                command = guarded(self._guard, command, imu, self._action_of, self._offset + self._scale)
            if command is not None and (self._guard is not None or self._edge is not None):
                self._prev_action = command.action  # fed back as the chair was sent it
                if self._edge is not None:
                    self._edge.ran(command)
            if command is not None:
                self._fault_since = None
                self._last = command
                return command
            faults.append("the network gave a non-finite action")
        return self._fault(t, "; ".join(faults) or "safe (latched): call reset() to drive again")

    def _refuse(self, t: float, why: str) -> Command:
        """Clause F7: a refused step runs nothing and takes nothing; the belts stop, the flippers stay."""
        self._refused += 1
        if self._fault_since is None:
            self._fault_since = self._last_step_s  # a clock fault is a fault from the last good time
        command = self._posture() if self._safe or self._last is None else self._clamp(self._last.command.copy())
        status = "safe" if self._safe else "hold"
        stamp = self._last_step_s if self._last_step_s is not None else 0.0
        return Command(stamp, status, command, self._action_of(command), False, self.contract.command_names,
                       f"{why}: step refused, belts stopped")

    def _act(self, t: float, imu: np.ndarray | None) -> Command | None:
        feeds = {}
        for side, entry in self._depth.items():
            frame = self._cameras[side].valid[1]
            if side not in self._stacks:
                self._stacks[side] = np.repeat(frame[None], self.frames[side], axis=0)
            else:
                self._stacks[side] = np.concatenate([self._stacks[side][1:], frame[None]])
            feeds[entry["name"]] = self._stacks[side][None]
        if self._imu_frames:
            imu = np.clip(imu, -self._imu_limit, self._imu_limit)
            if self._imu_stack is None:
                self._imu_stack = np.repeat(imu[None], self._imu_frames, axis=0)
            else:
                self._imu_stack = np.concatenate([self._imu_stack[1:], imu[None]])
            feeds["imu"] = self._imu_stack.mean(axis=0, dtype=np.float32)[None]
        if self.contract.input("proprio"):
            angles = self._encoders.valid[1] / self._angle_scale  # then the previous flipper targets, as the env has
            feeds["proprio"] = np.clip(np.r_[angles, self._prev_action[:len(angles)]], -1, 1).astype(np.float32)[None]
        feeds.update(self._state)
        out = dict(zip(self._outputs, self.session.run(self._outputs, feeds), strict=True))
        if self.contract.kind == "q":
            move = self._moves[int(out["action_index"][0])]
            targets = np.clip(self._targets + move * self._step_rad, -self._limit_rad, self._limit_rad)
            action, command = (targets / self._limit_rad).astype(np.float32), targets.astype(np.float32)
        else:
            action, command = out["action"][0], out["command"][0]
        if not (np.all(np.isfinite(action)) and np.all(np.isfinite(command))):
            return None
        if self.contract.kind == "q":
            self._targets = targets
        for i, o, _ in self._state_shapes:
            self._state[i] = out[o]
        self._prev_action = action.astype(np.float32)
        return Command(t, "ok", self._clamp(command), action, True, self.contract.command_names)

    def _fault(self, t: float, reason: str) -> Command:
        if self._fault_since is None:
            self._fault_since = t
        if self._safe or t - self._fault_since >= self.config.safe_after_s:
            self._safe = self.config.latch_safe or self._safe
            posture = self._posture()
            return Command(t, "safe", posture, self._action_of(posture), False, self.contract.command_names, reason)
        if self._last is None:
            posture = self._posture()
            return Command(t, "hold", posture, self._action_of(posture), False, self.contract.command_names,
                           reason + " (no command yet: flippers held where they are, belts stopped)")
        # the flippers keep their last target, the belts stop: nothing drives on an input that is not valid
        last = self._last
        return Command(t, "hold", last.command.copy(), last.action.copy(), False, last.names, reason)

    def _action_of(self, command: np.ndarray) -> np.ndarray:
        """The env-scale action of a physical command (the contract's map, inverted)."""
        return np.clip((command - self._offset) / self._scale, -1.0, 1.0).astype(np.float32)

    def _clamp(self, command: np.ndarray) -> np.ndarray:
        """``command`` with its flipper components inside the contract's flipper limits (clause F9)."""
        command = command.astype(np.float32)
        command[:self.n_flippers] = np.clip(command[:self.n_flippers], self.limits[0], self.limits[1])
        return command

    def _posture(self) -> np.ndarray:
        """The safe posture's command: flippers at ``safe_flippers_rad`` or where the encoders last validly
        said, within the flipper limits; the rest as last commanded (zero before any command)."""
        command = self._last.command.copy() if self._last is not None else np.zeros(self._n_act, np.float32)
        if self.config.safe_flippers_rad is not None:
            command[:self.n_flippers] = self.config.safe_flippers_rad
        elif self._encoders.valid is not None:
            command[:self.n_flippers] = self._encoders.valid[1]
        return self._clamp(command)
