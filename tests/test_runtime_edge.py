"""The edge governor inside the on-robot runtime: it reads the front frame the network was given, the step's
IMU and the belts' commanded odometry, lowers the belt speed over an edge, and leaves every other step as it
was; a model it cannot serve is refused by name."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from flipper_rl.deploy import Runtime, RuntimeConfig
from flipper_rl.deploy.contract import ContractError
from flipper_rl.deploy.edge import EdgeCamera, EdgeConfig

G = 9.81


def _camera(model) -> EdgeCamera:
    cam = json.loads((model / "contract.json").read_text())["inputs"]
    cam = next(i for i in cam if i["name"].startswith("front"))["camera"]
    mount = cam["mount"]
    return EdgeCamera(width_px=cam["width_px"], height_px=cam["height_px"], hfov_deg=cam["hfov_deg"],
                      vfov_deg=cam["vfov_deg"], forward_m=mount["x_m"],
                      height_m=mount["z_above_axles_m"] + mount["axles_above_floor_m"],
                      tilt_down_deg=mount["tilt_down_deg"])


def _drive(rt: Runtime, frames) -> list:
    out = []
    for i, frame in enumerate(frames):
        t = 0.25 * i
        rt.depth("front", frame, t)
        rt.depth("back", np.full_like(frame, 2.0), t)
        rt.imu(t, [0.0, 0.0, 0.0], [0.0, 0.0, G])  # level and still
        rt.joints(t, 0.0, 0.0)
        out.append(rt.step(t))
    return out


def test_over_an_edge_it_lowers_the_belt_speed_and_elsewhere_leaves_the_command(exported_levers, edge_frame):
    _, model, _ = exported_levers
    camera = _camera(model)
    level = [edge_frame(camera, None).astype(np.float32)] * 12
    assert ([c.command.tolist() for c in _drive(Runtime(model, config=RuntimeConfig(edge=EdgeConfig())), level)]
            == [c.command.tolist() for c in _drive(Runtime(model), level)])
    # an edge 1.3 m ahead, then frames in which it has left the view: the odometry carries it in
    blind = np.zeros((camera.height_px, camera.width_px), np.float32)
    edge = [edge_frame(camera, 1.3).astype(np.float32)] + [blind] * 59
    plain = _drive(Runtime(model), edge)
    rt = Runtime(model, config=RuntimeConfig(edge=EdgeConfig(slow_fraction=0.25)))
    governed = _drive(rt, edge)
    speed = list(plain[0].names).index("belt_speed")
    fastest = float(rt._offset[speed] + rt._scale[speed])
    slowed = [c for c in governed if "edge governor" in c.reason]
    assert slowed and all(c.command[speed] <= 0.25 * fastest + 1e-5 and c.status == "ok" for c in slowed)
    first = governed.index(slowed[0])
    assert [c.command.tolist() for c in governed[:first]] == [c.command.tolist() for c in plain[:first]]
    assert "edge governor" not in governed[-1].reason  # passed: it let go
    rt.reset()
    assert rt._edge.governor.edge_m is None


def test_a_model_that_cannot_be_governed_is_refused_by_name(exported_small, exported_levers, tmp_path):
    _, small, _ = exported_small["actor-2d"]  # flippers only: no belt speed to lower
    with pytest.raises(ContractError, match="belt_speed"):
        Runtime(small, config=RuntimeConfig(edge=EdgeConfig()))
    _, model, _ = exported_levers
    old = tmp_path / "old"
    shutil.copytree(model, old)
    contract = json.loads((old / "contract.json").read_text())
    for entry in contract["inputs"]:
        if "camera" in entry:
            entry["camera"]["mount"].pop("axles_above_floor_m")
    (old / "contract.json").write_text(json.dumps(contract))
    with pytest.raises(ContractError, match="axles_above_floor_m"):
        Runtime(old, config=RuntimeConfig(edge=EdgeConfig()))
    with pytest.raises(ValueError, match="edge"):
        RuntimeConfig(edge={"slow_fraction": 0.25})
