"""The edge governor (flipper_rl.deploy.edge): what it calls an edge in a depth frame, how it carries it
between frames, and its cap; then the same governor around a controller in the simulation."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flipper_rl
from flipper_rl.control.edge_governed import edge_camera, split_edge
from flipper_rl.control.evaluation import run_episode
from flipper_rl.deploy.edge import EdgeCamera, EdgeConfig, EdgeGovernor

CAMERAS = {"20 deg": EdgeCamera(tilt_down_deg=20.0), "45 deg": EdgeCamera(tilt_down_deg=45.0)}


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_level_floor_is_no_edge(name, edge_frame):
    governor = EdgeGovernor(EdgeConfig(), CAMERAS[name])
    assert governor.see(edge_frame(CAMERAS[name], None), 0.0) is None
    assert governor.step(edge_frame(CAMERAS[name], None), 0.0, 0.05) == 1.0 and governor.edge_m is None


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(sorted(CAMERAS)), edge_m=st.floats(0.0, 1.0), drop_m=st.floats(0.12, 0.25),
       pitch_deg=st.floats(-5.0, 5.0))
def test_an_edge_in_view_is_found_just_short_of_where_it_is(name, edge_m, drop_m, pitch_deg, edge_frame):
    # a flight's first tread below (rises of 0.12-0.20 m), 0.1 m inside the floor the camera sees at this pitch,
    # and no farther than 1.55 m: past that the 20 deg camera's rays graze the edge of a 0.12 m drop and its
    # shadow looks like a gentle slope, not a fall steeper than min_slope_deg
    camera = CAMERAS[name]
    governor = EdgeGovernor(EdgeConfig(), camera)
    pitch = math.radians(pitch_deg)
    nearest_m = governor.nearest_view_m(pitch) + 0.1
    farthest_m = min(_farthest_floor_m(camera, pitch) - 0.1, 1.55)
    edge_m = nearest_m + edge_m * (farthest_m - nearest_m)
    seen = governor.see(edge_frame(camera, edge_m, drop_m, pitch), pitch)
    assert seen is not None and edge_m - 0.2 <= seen <= edge_m + 1e-9


def _farthest_floor_m(camera, pitch_rad: float, range_m: float = 4.5) -> float:
    """How far ahead of the chassis centre the camera's top row meets level floor, within its range (m)."""
    a = math.radians(camera.tilt_down_deg) - pitch_rad
    up = math.tan(math.radians(camera.vfov_deg) / 2) * (1 - 1 / camera.height_px)  # the top row's centre
    falls, ahead = math.sin(a) - up * math.cos(a), math.cos(a) + up * math.sin(a)
    z = min(camera.height_m / falls, range_m) if falls > 0 else range_m
    return z * ahead + camera.forward_m


def test_a_gentle_ramp_down_is_no_edge_and_a_steep_one_is():
    camera = CAMERAS["20 deg"]
    governor = EdgeGovernor(EdgeConfig(min_slope_deg=20.0), camera)
    forward = np.linspace(0.0, 5.0, 2001)
    for slope_deg, is_edge in ((7.0, False), (30.0, True)):
        ramp = lambda x, s=slope_deg: np.where(x < 1.4, 0.0, -(x - 1.4) * math.tan(math.radians(s)))  # noqa: E731
        frame = _ramp_frame(camera, forward, ramp(forward))
        assert (governor.see(frame, 0.0) is not None) is is_edge


def _ramp_frame(camera, forward, height):
    """The z-depth of each pixel's ray onto a floor of ``height`` (m) at ``forward`` (m ahead of the centre)."""
    a = math.radians(camera.tilt_down_deg)
    up = np.tan(math.radians(camera.vfov_deg) / 2) * (1 - 2 * (np.arange(camera.height_px) + 0.5) / camera.height_px)
    z = np.zeros(camera.height_px)
    for i, u in enumerate(up):
        falls, ahead = math.sin(a) - u * math.cos(a), math.cos(a) + u * math.sin(a)
        ray_z = (forward - camera.forward_m) / ahead  # z-depth at each floor sample's forward distance
        below = camera.height_m - ray_z * falls <= height  # the ray is at or below the floor there
        if falls > 0 and below.any():
            z[i] = ray_z[np.argmax(below)] if ray_z[np.argmax(below)] <= 4.5 else 0.0
    return np.repeat(z[:, None], camera.width_px, axis=1)


def test_an_edge_nearer_than_the_view_is_taken_where_the_view_starts(edge_frame):
    camera = CAMERAS["20 deg"]
    governor = EdgeGovernor(EdgeConfig(), camera)
    assert governor.see(edge_frame(camera, 0.3, drop_m=0.12), 0.0) is None  # one rise down, 0.7 m on: a gentle fall
    frame = edge_frame(camera, 0.3, drop_m=0.5)  # every ray lands past it, on a floor three rises down
    assert governor.see(frame, 0.0) == -math.inf
    assert governor.step(frame, 0.0, 0.0) == 1.0 and governor.edge_m == pytest.approx(governor.nearest_view_m(0.0))


def test_an_edge_that_left_the_view_is_carried_by_odometry_and_slowed_for_until_passed(edge_frame):
    camera, cfg = CAMERAS["20 deg"], EdgeConfig(slow_before_m=0.5, slow_after_m=0.5, slow_fraction=0.25)
    governor = EdgeGovernor(cfg, camera)
    assert governor.step(edge_frame(camera, 1.5), 0.0, 0.0) == 1.0
    first = governor.edge_m
    blind = np.zeros((camera.height_px, camera.width_px))  # no readings: nothing new to see
    caps, edges = [], []
    for _ in range(30):
        caps.append(governor.step(blind, 0.0, 0.1))
        edges.append(governor.edge_m)
    travelled = 0.1 * np.arange(1, 31)
    for cap, edge, t in zip(caps, edges, travelled, strict=True):
        left = first - t
        if left < -0.5 - 1e-9:
            assert edge is None and cap == 1.0
        else:
            assert edge == pytest.approx(left)
            assert cap == (0.25 if left <= 0.5 + 1e-9 else 1.0)
    assert governor.slowed_steps == sum(c < 1 for c in caps) > 0


def test_an_edge_that_should_be_in_view_and_is_not_is_forgotten(edge_frame):
    camera = CAMERAS["45 deg"]  # its view starts 0.69 m ahead: an edge 1.5 m ahead is well inside it
    governor = EdgeGovernor(EdgeConfig(), camera)
    governor.step(edge_frame(camera, 1.5), 0.0, 0.0)
    assert governor.edge_m is not None
    governor.step(edge_frame(camera, None), 0.0, 0.0)  # the floor goes on where it was seen to end
    assert governor.edge_m is None


def test_it_does_not_look_while_the_chassis_is_pitched(edge_frame):
    camera = CAMERAS["20 deg"]
    governor = EdgeGovernor(EdgeConfig(level_deg=8.0), camera)
    assert governor.step(edge_frame(camera, 1.5), math.radians(12.0), 0.0) == 1.0 and governor.edge_m is None


def test_a_frame_of_another_size_and_bad_settings_are_refused_by_name():
    governor = EdgeGovernor(EdgeConfig(), CAMERAS["20 deg"])
    with pytest.raises(ValueError, match=r"depth_m has shape \(10, 34\); allowed: .*\(34, 34\)"):
        governor.see(np.zeros((10, 34)), 0.0)
    with pytest.raises(ValueError, match="slow_fraction=1.5"):
        EdgeConfig(slow_fraction=1.5)
    with pytest.raises(ValueError, match="height_m=0"):
        EdgeCamera(height_m=0.0)


def test_the_suffix_names_the_governor():
    assert split_edge("pretrained-carry+edge")[0] == "pretrained-carry" and split_edge("pretrained-carry+edge")[1]
    assert split_edge("+edge") == ("+edge", None) and split_edge("scripted") == ("scripted", None)


# --- around a controller, real physics ---------------------------------------------------------------
def _episode(terrain: str, governed: bool, seed: int = 0):
    from flipper_rl.agents.policies.load import controller_factory

    env = gym.make(flipper_rl.PASSENGER_ENV_ID, terrain=terrain, passenger_kg=80.0)
    try:
        factory, _ = controller_factory("scripted+edge" if governed else "scripted", flipper_rl.PASSENGER_ENV_ID)
        controller = factory(seed)
        return run_episode(env, controller, seed), controller
    finally:
        env.close()


def test_the_camera_is_the_robots():
    env = gym.make(flipper_rl.PASSENGER_ENV_ID, terrain="standard")
    camera = edge_camera(env.unwrapped)
    env.close()
    assert (camera.forward_m, camera.height_m, camera.tilt_down_deg) == (0.42, pytest.approx(0.6), 20.0)


def test_on_a_flight_down_it_slows_the_chair_and_where_it_never_slows_the_episode_is_the_one_without_it():
    (plain, _), (slowed, governed) = _episode("stairs-down", False), _episode("stairs-down", True)
    assert governed.active_steps > 0 and slowed.steps > plain.steps
    (up, _), (up_governed, governed_up) = _episode("standard", False), _episode("standard", True)
    assert governed_up.active_steps == 0
    assert (up_governed.steps, up_governed.episode_return, up_governed.success) == (
        up.steps, up.episode_return, up.success)


def test_both_wrappers_compose_by_name_the_guard_outside():
    from flipper_rl.agents.policies.load import controller_factory
    from flipper_rl.control.edge_governed import EdgeGovernedController
    from flipper_rl.control.guarded import GuardedController

    factory, _ = controller_factory("scripted+edge+guard", flipper_rl.PASSENGER_ENV_ID)
    controller = factory(0)
    assert isinstance(controller, GuardedController) and isinstance(controller.inner, EdgeGovernedController)
