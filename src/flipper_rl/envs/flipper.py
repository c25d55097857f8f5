"""FlipperStairs-v0: a tracked wheelchair that must climb a flight of stairs with its flippers."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from flipper_rl.envs.chair import Chair
from flipper_rl.envs.observation import (  # noqa: F401  (FRAMES re-exported: a documented constant of the env)
    FRAMES,
    SensorStacks,
    flip_direction,
    observation_space,
    proprio_vector,
    step_info,
)
from flipper_rl.envs.options import (  # noqa: F401  (names re-exported: the env's documented constants)
    MAX_START_X_JITTER_M,
    MAX_START_Y_JITTER_M,
    MAX_START_YAW_JITTER_DEG,
    MAX_SUBSTEPS,
    RANDOM_TERRAINS,
    RENDER_PX_LIMITS,
    RESET_OPTIONS,
    TERRAIN_NAMES,
    TERRAIN_TYPES,
    check_action,
    episode_terrain,
)
from flipper_rl.envs.seat_log import SeatStream
from flipper_rl.envs.spec import FlipperEnvSpec
from flipper_rl.sim.divergence import physics_failed
from flipper_rl.sim.privileged import privileged_state
from flipper_rl.sim.rendering import SceneRenderer
from flipper_rl.sim.rewards import TERMS
from flipper_rl.sim.robot import RobotHandles
from flipper_rl.sim.scene import build_model
from flipper_rl.sim.sensors import DepthCamera, Imu
from flipper_rl.sim.terrain.course import CourseSpec
from flipper_rl.sim.terrain.stairs import StairSpec
from flipper_rl.validation import check_choice


class FlipperStairsEnv(gym.Env):
    """Cross a terrain (by default climb a flight of stairs) by setting the angles of two flipper pairs.

    The robot drives forward on its belts at a constant speed; the agent only
    sets the front and rear flipper angles, as in Paolo, Tai & Liu (2017).

    ## Action space
    ``Box(-1, 1, (2,), float32)``: target angle of the front pair and of the rear
    pair, scaled to -90..+90 deg (positive = flipper tip raised); on a four-flipper robot four targets,
    ``proprio`` (8,) and ``privileged`` (27,) (:mod:`flipper_rl.sim.flipper_topology`). Values outside
    [-1, 1] are clipped; NaN, infinity or a wrong shape raise ValueError. The
    servos move at most about 57 deg/s, so a target is reached over several steps.
    ``actions`` can append a seat and a belt-speed component (:mod:`flipper_rl.envs.actions`).

    ## Observation space
    ``Dict``:

    | key | shape | units |
    |---|---|---|
    | ``front_depth`` | (4, 34, 34) float32 | z-depth (m), 0 = no reading, range 0.5-4.5 m, oldest first |
    | ``back_depth`` | (4, 34, 34) float32 | as above, rear camera |
    | ``imu`` | (6,) float32 | gyro x, y, z (rad/s), specific force x, y, z (m/s^2), body frame; |
    |  |  | mean of the last 4 control instants |
    | ``proprio`` (if ``proprioception``) | (4,) float32 | flipper angles / 90 deg, previous flipper targets |
    | ``privileged`` (if ``privileged``) | (23,) float32 | simulator state for training critics only: |
    |  |  | pose, velocities, flipper angles and rates, the flight, distances (:mod:`flipper_rl.sim.privileged`) |

    Frames are 0.25 s apart; after a reset all four slots hold the first frame.

    ## Rewards
    The paper's reward (``reward="paper"``, default), term by term in :mod:`flipper_rl.sim.rewards`;
    ``reward="shaped"`` adds a height-gain term; ``reward="comfort"`` scores the seat's ride (ISO 2631-1
    weighted acceleration, jerk, seat pitch) instead of the chassis' swing. Each term is in
    ``info["reward_<term>"]`` and they sum to the step's reward.

    ## Episode end
    - terminated: the chassis tilts past ``flip_tilt_deg`` (flipped over, -1000): the tilt is
      the angle between the chassis' up axis and the vertical, so it counts a flip over the back
      (climbing), over the nose (descending) and onto a side alike (``info["flip_direction"]``
      says which: ``"back"``, ``"nose"`` or ``"side"``); or its centre crosses the goal line
      (+100) while above the goal's surface (the top landing of a flight up, the last flat of a
      course).
    - terminated with ``info["physics_failure"]``: the simulation diverged (MuJoCo found a non-finite or
      huge state and reset it; an absurd robot file or an unstable physics step), reward 0, neither a flip
      nor a goal.
    - truncated: after ``max_episode_steps`` (150 = 37.5 s) steps, added by the
      registered TimeLimit wrapper.

    ## Arguments
    ``env_spec``: a :class:`~flipper_rl.envs.spec.FlipperEnvSpec`, the env part by part (terrain, chair
    and passenger, actions, sensors, reward, timing, episode, randomisation, rendering:
    :mod:`flipper_rl.envs.parts`); ``render_mode``: None, ``"rgb_array"`` (chase camera) or
    ``"depth_array"``; any keyword of :data:`~flipper_rl.envs.spec.KEYWORDS` sets one field of one
    part (``belt_speed_mps=0.3``), over the spec's. Every part is checked in the constructor; a bad
    value raises ValueError naming its keyword, the value and what is allowed (the ranges:
    :mod:`flipper_rl.envs.options`), an unknown keyword TypeError.
    """

    metadata = {"render_modes": ["rgb_array", "depth_array"], "render_fps": 4}

    def __init__(self, env_spec: FlipperEnvSpec | None = None, render_mode: str | None = None, **keywords: Any):
        # Every part checks itself here, before any work: a bad value must fail now, naming its keyword,
        # and not at reset or deep inside MuJoCo.
        spec = FlipperEnvSpec.from_keywords(env_spec, **keywords)
        check_choice("render_mode", render_mode, (None, *self.metadata["render_modes"]))
        self.env_spec = spec
        timing, sensors = spec.timing, spec.sensors
        self.n_substeps, self._chunks = timing.n_substeps, list(timing.chunks)
        self.imu_samples_per_step = timing.imu_samples_per_step
        self.start_jitter = spec.episode.start_jitter
        self.camera_spec = sensors.camera_spec
        self.chair = Chair(spec.chair, spec.actions, spec.layout, spec.randomization.resolved, self.camera_spec)
        self.robot_description, self.layout = self.chair.description, self.chair.layout
        self.terrain = spec.terrain.terrain
        self.distribution = spec.terrain.resolved_distribution
        self.belt_speed_mps = spec.actions.belt_speed_mps
        self.control_dt_s, self.physics_dt_s = timing.control_dt_s, timing.physics_dt_s
        self.flip_tilt_rad = float(np.radians(spec.episode.flip_tilt_deg))
        self.weights = spec.reward
        self.imu = Imu(sensors.imu)
        # the comfort reward reads the seat at the physics rate (the other variants step in chunks)
        self._seat_stream = SeatStream() if spec.reward.variant == "comfort" else None
        self.proprioception, self.privileged = sensors.proprioception, sensors.privileged
        self.render_mode = render_mode
        self._renderer = SceneRenderer(spec.render.render_width, spec.render.render_height)

        self.observation_space = observation_space(self.camera_spec, self.imu.spec.bounds, self.proprioception,
                                                   self.privileged, self.layout.flippers)
        self.action_space = self.layout.space()

        self.stairs: StairSpec | None = None
        self.model: mujoco.MjModel | None = None
        self.substep_hook = None
        """Optional callable(env) run after each IMU sample inside a step (videos use it)."""
        self.physics_hooks: list = []
        """Callables(env) run after every physics step (the deploy bridge's IMU at the physics rate, the seat
        log of :mod:`flipper_rl.envs.seat_log`); each owner adds and removes its own."""

    # --- episode ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        spec = episode_terrain(options, self.terrain, self.distribution, self.np_random)
        self._load(spec)
        jx, jy, jyaw = self.start_jitter
        rng = self.np_random
        start = rng.uniform(-jx, jx), rng.uniform(-jy, jy), rng.uniform(-jyaw, jyaw)
        # The episode's draw comes after the start pose, so that without randomisation the random
        # stream (and every episode) is what it was before randomisation existed.
        self.perturbation = self.chair.start(self.data, rng, self._chunks, self.physics_dt_s, self.n_substeps,
                                             self.belt_speed_mps)
        # The terrain's start pose (0 but on a flight met at an angle and a side slope), jittered as any
        # start is; on a side slope the sideways jitter moves the start up or down the slope.
        x_m, y_m, yaw_rad = start[0], start[1] + spec.start_y_m, start[2] + spec.start_yaw_rad
        roll_rad = spec.start_roll_rad
        z_m = spec.start_height_m if roll_rad == 0.0 else spec.start_height_m + start[1] * np.tan(roll_rad)
        self.robot.place(x_m, y_m, yaw_rad, z_m=z_m, chassis_height_m=self.robot_description.chassis_height_m,
                         roll_rad=roll_rad)
        self.robot.set_belt_speed(0.0)
        # Let the suspension-free robot settle onto the floor before the belts start.
        self.chair.level_seat()
        mujoco.mj_step(self.model, self.data, nstep=self.n_substeps)
        self.robot.set_belt_speed(self.chair.belt_mps)
        self.data.time = 0.0

        self._steps = 0
        self._prev_action = np.zeros(self.layout.size, dtype=np.float32)
        self._x_prev = float(self.robot.position[0])
        self._z0 = self._z_prev = float(self.robot.position[2])
        self._stacks = SensorStacks(self._capture(self.front_cam), self._capture(self.back_cam), self._read_imu())
        if self._seat_stream is not None:
            self._seat_stream.attach(self)
        obs, info = self._report(np.zeros(3), {t: 0.0 for t in TERMS}, 0.0)
        info.update(self.chair.costs(False, info["tilt_rad"]), physics_failure=False)
        return obs, info

    def step(self, action):
        if self.model is None:
            raise RuntimeError("call reset() before step()")
        act = check_action(action, self.layout.size, self.layout.n_flippers)

        sq_gyro = np.zeros(3)
        for steps, apply, sample in self.chair.pieces:
            if apply:  # after the action delay, if the episode has one
                self.chair.apply(act)
            self.chair.level_seat()
            self.chair.steer()
            if not self.physics_hooks:
                mujoco.mj_step(self.model, self.data, nstep=steps)
            else:  # one physics step at a time (the same trajectory: nstep only loops mj_step)
                # the names bound once: this loop runs 400 times a simulated second under the seat log
                mj_step, model, data, hooks = mujoco.mj_step, self.model, self.data, self.physics_hooks
                for _ in range(steps):
                    mj_step(model, data)
                    for hook in hooks:
                        hook(self)
            if sample:
                sq_gyro += self.robot.gyro ** 2
                if self.substep_hook is not None:
                    self.substep_hook(self)
        sq_gyro /= self.imu_samples_per_step

        self._steps += 1
        front, back = self._capture(self.front_cam), self._capture(self.back_cam)
        imu_now = self._read_imu()
        self._stacks.push(front, back, imu_now)

        x, _, z = self.robot.position
        delta = float(x - self._x_prev)
        delta_z = float(z - self._z_prev)
        self._x_prev, self._z_prev = float(x), float(z)
        tilt = self.robot.tilt_rad
        # A diverged simulation (MuJoCo reset the state) ends the episode as its own termination: it is
        # neither a flip nor a goal, and its step is worth nothing.
        failed = physics_failed(self.data)
        flipped = not failed and tilt > self.flip_tilt_rad
        goal = not (failed or flipped) and x >= self.stairs.goal_x and z > self.stairs.goal_height_m
        seat = self._seat_stream.step() if self._seat_stream is not None else None
        terms = self.weights.terms(sq_gyro, imu_now[3:], delta, flipped, goal, delta_z, seat)
        if failed:
            terms = dict.fromkeys(terms, 0.0)
        reward = float(sum(terms.values()))
        self._prev_action = act.astype(np.float32)
        obs, info = self._report(sq_gyro, terms, delta, tilt)
        info.update(self.chair.costs(bool(flipped), tilt), physics_failure=failed)
        return obs, reward, bool(flipped or goal or failed), False, info

    @property
    def latest_imu(self) -> np.ndarray:
        """The newest IMU reading (6,), the last of the 4 the observation's ``imu`` averages."""
        return self._stacks.imu[-1].copy()

    # --- helpers ---------------------------------------------------------------------
    def _load(self, stairs: StairSpec | CourseSpec) -> None:
        if stairs != self.stairs or self.model is None:
            self.model = build_model(stairs, self.physics_dt_s, self.robot_description)
            # The scene's offscreen framebuffer is 640 x 480; a larger chase image needs a larger one.
            vis = self.model.vis.global_
            vis.offwidth = max(int(vis.offwidth), self._renderer.width)
            vis.offheight = max(int(vis.offheight), self._renderer.height)
            self.front_cam = DepthCamera(self.model, "front_depth", self.camera_spec)
            self.back_cam = DepthCamera(self.model, "back_depth", self.camera_spec)
            self._renderer.close()
            fresh = True
        else:
            fresh = False
        self.stairs = stairs
        self.data = mujoco.MjData(self.model)
        # A reused model's belt surfacevel was scaled by the last episode: pass the compiled values.
        self.robot = RobotHandles(self.model, self.data, None if fresh else self.chair.belt_nominal)
        self.chair.load(self.model, self.robot, fresh)

    def _capture(self, camera: DepthCamera) -> np.ndarray:
        return self.chair.sensors.depth(camera.capture(self.data), camera is self.front_cam, self.np_random)

    def _read_imu(self) -> np.ndarray:
        gyro, accel = self.chair.sensors.imu(self.robot.gyro, self.robot.accel, self.np_random)
        return self.imu.read(gyro, accel, self.np_random)

    def _report(self, sq_gyro: np.ndarray, terms: dict[str, float], delta: float, tilt: float | None = None
                ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The observation and the info dict (:mod:`flipper_rl.envs.observation`) after a reset or a step."""
        info = step_info(self.robot, self.stairs, self._z0, sq_gyro, terms, delta, self._steps * self.control_dt_s,
                         tilt)
        info.update(self.chair.info(self.data, tilt))
        n = self.layout.n_flippers
        proprio = proprio_vector(self.robot, self._prev_action[:n]) if self.proprioception else None
        privileged = privileged_state(self.robot, self.stairs) if self.privileged else None
        return self._stacks.observation(proprio, privileged), info

    # --- ground truth for reference controllers (never part of the observation) ------
    def true_state(self) -> dict[str, Any]:
        """Pose, flipper angles, the terrain (``"stairs"`` is its older name) and the robot's description:
        for scripted controllers and tests only."""
        return {
            "position_m": self.robot.position.copy(), "pitch_rad": self.robot.pitch_rad,
            "flipper_angles_rad": self.robot.flipper_angles_rad, "stairs": self.stairs, "terrain": self.stairs,
            "robot": self.robot_description,
        }

    def depth_images(self) -> tuple[np.ndarray, np.ndarray]:
        """Latest front and back depth frames (34 x 34, metres)."""
        return self._stacks.front[-1].copy(), self._stacks.back[-1].copy()

    def render(self):
        if self.render_mode == "rgb_array":
            return self._renderer.chase(self.model, self.data)
        if self.render_mode == "depth_array":
            return np.concatenate(self.depth_images(), axis=1)
        return None

    def close(self) -> None:
        self._renderer.close()

