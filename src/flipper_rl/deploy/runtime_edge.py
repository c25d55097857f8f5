"""The edge governor inside the on-robot runtime (``RuntimeConfig(edge=EdgeConfig(...))``).

On every ``ok`` step, before the tip-over guard, :class:`~flipper_rl.deploy.edge.EdgeGovernor` reads the
front camera's newest frame on the policy's grid (the frame the network was given), the pitch from the
IMU the runtime took for the step (through the guard's complementary filter) and the distance the last
command's belt speed ran over one control period; where it caps the belts the command's belt speed is
lowered to that fraction of the contract's fastest. It needs a model that sees the front camera, reads
the IMU and commands the belt speed (the chair that carries a person), and a contract that says how high
its camera sits above the floor (``mount.axles_above_floor_m``, exported since 2026-12-25).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flipper_rl.deploy.contract import Contract, ContractError
from flipper_rl.deploy.edge import EdgeCamera, EdgeConfig, EdgeGovernor
from flipper_rl.deploy.guard import GuardConfig, PitchFilter


class RuntimeEdge:
    """The governor, its pitch filter and its odometry for one runtime (module docstring)."""

    def __init__(self, contract: Contract, config: EdgeConfig) -> None:
        where = contract.model_path.parent
        front = [i for i in contract.input("depth") if i["name"].startswith("front")]
        if not front or not contract.input("imu"):
            raise ContractError(f"{where}: the edge governor needs the front camera and the IMU, and this model "
                                f"reads {[i['name'] for i in contract.inputs]}")
        names = list(contract.command_names)
        if "belt_speed" not in names:
            raise ContractError(f"{where}: the edge governor slows the belts through the command's belt_speed, and "
                                f"this model commands {names}")
        cam = front[0]["camera"]
        mount = cam["mount"]
        if "axles_above_floor_m" not in mount:
            raise ContractError(f"{where}: the edge governor needs the camera's height above the floor "
                                "(mount.axles_above_floor_m); export the model again")
        self.speed_index = names.index("belt_speed")
        self.period_s = float(contract.raw["control_period_s"])
        camera = EdgeCamera(width_px=int(cam["width_px"]), height_px=int(cam["height_px"]),
                            hfov_deg=float(cam["hfov_deg"]), vfov_deg=float(cam["vfov_deg"]),
                            forward_m=abs(float(mount["x_m"])),
                            height_m=float(mount["z_above_axles_m"]) + float(mount["axles_above_floor_m"]),
                            tilt_down_deg=float(mount["tilt_down_deg"]))
        self.governor = EdgeGovernor(config, camera)
        self.reset()

    def reset(self) -> None:
        self.governor.reset()
        self.pitch = PitchFilter(GuardConfig().filter_gain, self.period_s)
        self._speed_mps = 0.0

    def apply(self, command, frame_m: np.ndarray, imu: np.ndarray, action_of, fastest: np.ndarray):
        """``command`` (an ``ok`` :class:`~flipper_rl.deploy.runtime_types.Command`) as the governor leaves it;
        ``action_of`` maps a physical command to its action, ``fastest`` is the command of the action at +1."""
        pitch = self.pitch.update(imu[:3], imu[3:])
        cap = self.governor.step(frame_m, pitch, self._speed_mps * self.period_s)
        i = self.speed_index
        out = command.command.astype(np.float32)
        if cap < 1.0 and out[i] > cap * fastest[i]:
            out[i] = np.float32(cap * fastest[i])
            command = replace(command, command=out, action=action_of(out), reason="edge governor: slowed for an edge")
        return command

    def ran(self, command) -> None:
        """The step's final command (after the tip-over guard): the belts' speed the odometry carries on."""
        self._speed_mps = float(command.command[self.speed_index]) * command.belt_scale if command.drive else 0.0
