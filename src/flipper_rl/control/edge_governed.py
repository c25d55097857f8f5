"""Any controller with the deploy layer's edge governor between it and the simulated chair.

:class:`EdgeGovernedController` wraps a controller (``reset(seed)``, ``act(obs, env)``) and caps its belt
speed with a :class:`~flipper_rl.deploy.edge.EdgeGovernor` fed as on a robot: the front camera's newest
depth frame from the observation (the policy's grid, with the env's camera noise and dropouts), the
chassis' pitch from the IMU's step mean (:class:`~flipper_rl.control.guarded.StepMeanImu`, its own random
stream, through the tip-over guard's complementary filter) and the distance the belts were commanded to
run (the speed the chair was asked for times the control period: a robot's track encoders, without slip).
Where the layout has the speed lever the cap is the lever's (its slowest, 0.25, is the governor's default),
so the env's own lever delay applies; otherwise :class:`~flipper_rl.control.belts.BeltDriver` plays the
belt driver. Where it never caps, an episode is the very episode without it.

The governor's camera comes from the robot description, as an integrator would measure it once: the
mount's forward offset and tilt, and its height above level floor (the mount's height above the axles
plus the pulleys' radius).
"""

from __future__ import annotations

import numpy as np

from flipper_rl.control.belts import BeltDriver
from flipper_rl.control.guarded import StepMeanImu
from flipper_rl.control.names import split_suffix
from flipper_rl.deploy.edge import EdgeCamera, EdgeConfig, EdgeGovernor
from flipper_rl.deploy.guard import GuardConfig, PitchFilter
from flipper_rl.envs.actions import MIN_SPEED_FRACTION

EDGE_IMU_STREAM = 0xED6E
"""Mixed with the episode's seed: the stream of the governor's IMU samples."""
EDGE_SUFFIX = "+edge"
"""A controller name with this suffix (``pretrained-carry+edge``) is that controller behind
:data:`CARRY_EDGE`, wherever a controller is named (before ``+guard`` where both are wanted)."""
CARRY_EDGE = EdgeConfig()
"""The governor of the chair that carries a person: the slowest belt speed from 0.2 m before an edge to
0.4 m past it (docs/guard.md)."""


def split_edge(spec: str) -> tuple[str, EdgeConfig | None]:
    """(the controller's own name, the governor it runs behind or None) for a controller name."""
    name, governed = split_suffix(spec, EDGE_SUFFIX)
    return name, CARRY_EDGE if governed else None


def edge_factory(factory, config: EdgeConfig | None):
    """A controller factory (seed -> controller) whose controllers run behind ``config``'s governor."""
    if config is None:
        return factory
    return lambda seed: EdgeGovernedController(factory(seed), config)


def edge_camera(env) -> EdgeCamera:
    """The front camera of ``env``'s robot, for the governor (module docstring)."""
    spec, robot = env.camera_spec, env.robot_description
    return EdgeCamera(width_px=spec.width_px, height_px=spec.height_px, hfov_deg=spec.hfov_deg,
                      vfov_deg=spec.vfov_deg, forward_m=robot.cameras.x_m,
                      height_m=robot.cameras.z_m + robot.tracks.pulley_radius_m, tilt_down_deg=robot.cameras.tilt_deg)


class EdgeGovernedController:
    """``inner`` behind the edge governor (module docstring).

    Attributes:
        governor: The current episode's governor (``slowed_steps``: the control steps it capped the belts).
        active_steps: The same count, under the name the evaluation reports a guard's takeovers by.
    """

    def __init__(self, inner, config: EdgeConfig | None = None) -> None:
        self.inner = inner
        self.config = config or CARRY_EDGE
        self.governor: EdgeGovernor | None = None
        self.imu = StepMeanImu(EDGE_IMU_STREAM)

    @property
    def active_steps(self) -> int:
        return 0 if self.governor is None else self.governor.slowed_steps

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)
        self.imu.reset(seed)
        self.governor = None

    def act(self, obs, env) -> np.ndarray:
        if self.governor is None:  # the first step of an episode: the robot's camera, period and belt speed
            self.governor = EdgeGovernor(self.config, edge_camera(env))
            self._pitch = PitchFilter(GuardConfig().filter_gain, env.control_dt_s)
            self._belts = BeltDriver(env)
            self._travel_mps = 0.0
        action = np.array(self.inner.act(obs, env), dtype=np.float64)
        imu = self.imu.read(env)
        pitch = self._pitch.update(imu[:3], imu[3:])
        cap = self.governor.step(obs["front_depth"][-1], pitch, self._travel_mps * env.control_dt_s)
        layout = env.layout
        if layout.speed_index is not None:
            if cap < 1.0:  # the lever's fraction, capped: the env applies it (with its delay)
                lever = 2.0 * (cap - MIN_SPEED_FRACTION) / (1.0 - MIN_SPEED_FRACTION) - 1.0
                action[layout.speed_index] = min(action[layout.speed_index], max(lever, -1.0))
            self._travel_mps = self._belts.nominal_mps * layout.speed_fraction(action)
        else:
            self._belts.drive(env, cap, action)
            self._travel_mps = self._belts.nominal_mps * cap
        return action.astype(np.float32)
