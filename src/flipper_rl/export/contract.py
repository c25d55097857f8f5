"""``contract.json``: what an exported policy expects from a robot and what it gives back, in units.

Written next to ``policy.onnx`` by :func:`flipper_rl.export.export_policy_dir` and read by the
torch-free runtime (:mod:`flipper_rl.deploy.contract`). Every number between the sensors and the
network is here or inside the graph: the depth cameras' grid, field of view, range and mounting
pose, the frame stack's length and spacing, the IMU's axes, units and averaging, the proprioception's
scaling, the action's bounds and its map to radians and metres per second, the robot description
and passenger range the policy was trained for, its model card.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flipper_rl.agents.policies.load import training_env_kwargs
from flipper_rl.deploy.contract import FORMAT
from flipper_rl.envs.actions import MIN_SPEED_FRACTION, check_actions
from flipper_rl.envs.discrete import MOVES
from flipper_rl.envs.observation import FRAMES
from flipper_rl.sim.robot import FLIPPER_LIMIT_RAD
from flipper_rl.sim.robot_description import load_robot
from flipper_rl.sim.sensors import DepthCameraSpec, ImuSpec

CONTROL_PERIOD_S = 0.25
DEFAULT_BELT_SPEED_MPS = 0.2
DEFAULT_STEP_DEG = 10.0

_IMU_COMPONENTS = [("gyro_x", "rad/s"), ("gyro_y", "rad/s"), ("gyro_z", "rad/s"),
                   ("specific_force_x", "m/s^2"), ("specific_force_y", "m/s^2"), ("specific_force_z", "m/s^2")]


def command_map(policy) -> list[dict[str, Any]]:
    """The command components of a continuous policy's action: name, units, and the affine map
    ``command = action * scale + offset`` from the env-scale action (what the env applies)."""
    kwargs = training_env_kwargs(policy)
    robot = load_robot(kwargs.get("robot"), kwargs.get("robot_map"))
    flipper_rad = float(np.radians(robot.servos.limit_deg))
    # one component per flipper servo of the robot's topology (two pairs, or four flippers), named as the layout does
    comps = [{"name": f"{s.name}_target", "units": "rad", "scale": flipper_rad, "offset": 0.0,
              "meaning": f"target angle of {s.label}, positive = tip raised"} for s in robot.flipper_servos]
    layout = check_actions(tuple(kwargs.get("actions", ("flippers",))), robot.seat.mechanism == "pitch",
                           tuple(s.name for s in robot.flipper_servos))
    if layout.seat_index is not None:
        comps.append({"name": "seat_pitch_target", "units": "rad", "offset": 0.0,
                      "scale": float(np.radians(robot.seat.pitch_limit_deg)),
                      "meaning": "seat pitch target, positive = front of the seat down"})
    if layout.speed_index is not None:
        belt = float(kwargs.get("belt_speed_mps", DEFAULT_BELT_SPEED_MPS))
        half = (1.0 - MIN_SPEED_FRACTION) / 2.0
        comps.append({"name": "belt_speed", "units": "m/s", "scale": belt * half,
                      "offset": belt * (MIN_SPEED_FRACTION + half), "meaning": "belt speed, both tracks"})
    if len(comps) != len(policy.low):
        raise ValueError(f"the policy acts with {len(policy.low)} components, its env's layout has {len(comps)}")
    return comps


def _camera(name: str, robot, camera: DepthCameraSpec, frames: int) -> dict[str, Any]:
    cams = robot.cameras
    sign = 1.0 if name == "front" else -1.0
    return {
        "width_px": camera.width_px, "height_px": camera.height_px,
        "hfov_deg": camera.hfov_deg, "vfov_deg": camera.vfov_deg,
        "min_range_m": camera.min_range_m, "max_range_m": camera.max_range_m,
        "model": "pinhole, principal point at the image centre, z-depth (distance along the optical axis)",
        "row_order": "row 0 at the top", "no_reading": 0.0,
        "out_of_range": "depth below min_range_m or above max_range_m, NaN or inf: no reading (0)",
        "mount": {"x_m": sign * cams.x_m, "z_above_axles_m": cams.z_m, "tilt_down_deg": cams.tilt_deg,
                  "axles_above_floor_m": robot.tracks.pulley_radius_m,
                  "looking": "forward" if name == "front" else "backward",
                  "frame": "chassis: x forward, y left, z up, origin at the chassis centre on the axle line"},
        "frames": frames, "frame_period_s": CONTROL_PERIOD_S, "order": "oldest first",
    }


def build_contract(policy, outputs: dict[str, Any], card: dict[str, Any] | None = None,
                   source: str = "") -> dict[str, Any]:
    """The contract of ``policy`` (as loaded by :func:`~flipper_rl.agents.policies.actor.load_policy`).

    Args:
        policy: The deployable policy (kind actor, q or recurrent).
        outputs: The graph's input and output names (:func:`flipper_rl.export.graph.export_onnx`).
        card: The model card of a shipped controller, copied in whole.
        source: What was exported (a shipped name or a path).
    """
    kind = getattr(policy, "kind", "actor")
    kwargs = training_env_kwargs(policy)
    robot = load_robot(kwargs.get("robot"), kwargs.get("robot_map"))
    camera = kwargs.get("camera")
    camera = DepthCameraSpec(**camera) if isinstance(camera, dict) else DepthCameraSpec()
    frames = 1 if kind == "recurrent" else FRAMES
    imu = ImuSpec()
    inputs: list[dict[str, Any]] = []
    spec = policy.step_spec if kind == "recurrent" else policy.spec
    for key in spec.keys:
        entry: dict[str, Any] = {"name": key.name, "shape": [-1, *key.shape], "dtype": "float32"}
        if key.kind == "stack":
            entry.update(role="depth", units="m", range=[0.0, camera.max_range_m],
                         camera=_camera(key.name.split("_")[0], robot, camera, frames),
                         in_graph="uint8 codec of training: round(d / (4.5 / 255)) clipped to 0..255, times the step")
        elif key.name == "imu":
            entry.update(role="imu", components=[{"name": n, "units": u} for n, u in _IMU_COMPONENTS],
                         frame="chassis body frame at the chassis centre: x forward, y left, z up; specific "
                               "force reads +9.81 m/s^2 on z standing level",
                         averaging={"readings": FRAMES, "period_s": CONTROL_PERIOD_S,
                                    "rule": "mean of the readings of the last 4 control periods (one per period, "
                                            "taken at the control instant in simulation)"},
                         saturation={"gyro_rad_s": imu.gyro_range_rad_s, "accel_mps2": imu.accel_range_mps2})
        elif key.name == "proprio":
            entry.update(role="proprio", range=[-1.0, 1.0], components=[
                *({"name": f"{s.name}_angle", "rule": "measured angle (rad) / (pi / 2)"} for s in robot.flipper_servos),
                *({"name": f"previous_{s.name}_action", "rule": "the previous step's env-scale action of this "
                   "flipper servo (the seat and speed levers are not fed back), 0 at the start"}
                  for s in robot.flipper_servos)],
                clip=[-1.0, 1.0], angle_scale_rad=float(FLIPPER_LIMIT_RAD))
        else:
            entry.update(role="vector", note="an observation entry of the training env")
        inputs.append(entry)
    contract: dict[str, Any] = {
        "format": FORMAT, "model": "policy.onnx", "kind": kind, "algo": policy.algo, "source": source,
        "control_period_s": CONTROL_PERIOD_S, "inputs": inputs, "graph": outputs,
        "env_id": policy.env_id, "env_kwargs": kwargs,
        "robot": {"name": robot.name, "fingerprint": robot.fingerprint(), "description": robot.to_dict()},
        "passenger_kg_range": (card or {}).get("passenger_kg_range"),
        "model_card": card,
    }
    if kind == "q":
        step_deg = float(kwargs.get("step_deg", DEFAULT_STEP_DEG))
        contract["discrete"] = {"moves": [list(m) for m in MOVES], "step_rad": float(np.radians(step_deg)),
                                "limit_rad": float(np.radians(robot.servos.limit_deg)),
                                "rule": "target += move * step_rad per control step, clipped to +-limit_rad; "
                                        "targets start at 0 at an episode's start",
                                "env_action": "targets / limit_rad"}
        contract["outputs"] = [{"name": "q_values", "shape": [-1, len(MOVES)]},
                               {"name": "action_index", "shape": [-1], "dtype": "int64"}]
    else:
        comps = command_map(policy)
        contract["outputs"] = [
            {"name": "action", "shape": [-1, len(comps)], "low": policy.low.tolist(), "high": policy.high.tolist(),
             "meaning": "env-scale action, what the training env applied"},
            {"name": "command", "shape": [-1, len(comps)], "components": comps,
             "rule": "command = action * scale + offset (inside the graph)"}]
    if kind == "recurrent":
        hidden = int(policy.actor.hidden)
        contract["state"] = [{"input": "h_in", "output": "h_out", "shape": [-1, hidden]},
                             {"input": "c_in", "output": "c_out", "shape": [-1, hidden]}]
        contract["state_rule"] = "zeros at an episode's start; feed each step's outputs to the next step"
    return contract
