"""The robot's sensors as the paper has them: two depth cameras and a 6-axis IMU.

Depth comes from ray casting (``mujoco.mj_multiRay``), so training needs no
OpenGL. Each pixel reports z-depth (distance along the optical axis, as a
Kinect does) in metres; a pixel whose surface is nearer than the minimum
range, farther than the maximum range, or absent reads 0 ("no reading"), the
Kinect convention. Images are row-major with row 0 at the top.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from flipper_rl.depth_codec import DEPTH_MAX_M, DEPTH_MIN_M
from flipper_rl.validation import bounds, validate_fields

MAX_DEPTH_PX = 256
"""Largest accepted depth image side (px). Ray casting costs about 0.3 us a ray: 256 x 256 on both
cameras makes a control step ~7 x slower than the default 34 x 34 (about 50 ms against 7)."""
MAX_ROBOT_CAMERA_PX = 1280
"""Largest side of a :class:`RobotCameraSpec` (a real camera's full resolution, 1280 x 720 on a D435)."""
MAX_IMU_RANGE = 1e4
"""Largest accepted IMU range or noise (rad/s or m/s^2), far above any MEMS part (+-2000 deg/s =
34.9 rad/s, +-200 g = 1962 m/s^2) and exact in float32, the observation's type."""

# Rays see the terrain only (geom group 0). The robot's own geoms are left out
# on purpose: with the cameras mounted ahead of the front and behind the rear
# flipper pivots, looking outward, no flipper posture in -90..+90 deg puts a
# flipper in view, and skipping ~30 robot geoms halves the ray-casting cost.
_RAY_GEOMGROUP = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)


@dataclass(frozen=True)
class DepthCameraSpec:
    """Intrinsics of a Kinect-like depth camera.

    Attributes:
        width_px: Image width in pixels, 1 to ``MAX_DEPTH_PX``.
        height_px: Image height in pixels, 1 to ``MAX_DEPTH_PX``.
        hfov_deg: Horizontal field of view (deg), in (0, 180).
        vfov_deg: Vertical field of view (deg), in (0, 180).
        min_range_m: Nearest readable depth (m), > 0 and below ``max_range_m``.
        max_range_m: Farthest readable depth (m), at most ``DEPTH_MAX_M`` (4.5).
    """

    width_px: int = field(default=34, metadata=bounds(ge=1, le=MAX_DEPTH_PX))
    height_px: int = field(default=34, metadata=bounds(ge=1, le=MAX_DEPTH_PX))
    # Below 180 deg: the ray directions scale with tan(fov / 2), infinite at 180.
    hfov_deg: float = field(default=57.0, metadata=bounds(gt=0, lt=180))
    vfov_deg: float = field(default=43.0, metadata=bounds(gt=0, lt=180))
    # The observation space and the uint8 storage codec cover 0..DEPTH_MAX_M only.
    min_range_m: float = field(default=DEPTH_MIN_M, metadata=bounds(gt=0, lt=DEPTH_MAX_M))
    max_range_m: float = field(default=DEPTH_MAX_M, metadata=bounds(gt=0, le=DEPTH_MAX_M))

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.min_range_m >= self.max_range_m:
            raise ValueError(f"min_range_m={self.min_range_m!r} with max_range_m={self.max_range_m!r}; "
                             "allowed: min_range_m < max_range_m")


@dataclass(frozen=True)
class RobotCameraSpec(DepthCameraSpec):
    """A real depth camera at its own resolution, for what the deploy bridge and bags render (the
    policy's observation camera stays a :class:`DepthCameraSpec`). Defaults: an Intel RealSense D435's
    424 x 240 depth mode, 87 x 58 deg field of view, 0.2-10 m. Ray casting costs about 0.3 us a ray:
    424 x 240 on both cameras adds about 60 ms a control step.
    """

    width_px: int = field(default=424, metadata=bounds(ge=1, le=MAX_ROBOT_CAMERA_PX))
    height_px: int = field(default=240, metadata=bounds(ge=1, le=MAX_ROBOT_CAMERA_PX))
    hfov_deg: float = field(default=87.0, metadata=bounds(gt=0, lt=180))
    vfov_deg: float = field(default=58.0, metadata=bounds(gt=0, lt=180))
    min_range_m: float = field(default=0.2, metadata=bounds(gt=0, lt=65.535))
    # uint16 millimetres reach 65.535 m
    max_range_m: float = field(default=10.0, metadata=bounds(gt=0, le=65.535))


class DepthCamera:
    """A depth image from a named MJCF camera by ray casting."""

    def __init__(self, model: mujoco.MjModel, camera_name: str, spec: DepthCameraSpec | None = None):
        self.model = model
        self.spec = spec or DepthCameraSpec()
        self.cam_id = model.camera(camera_name).id
        s = self.spec
        u = np.tan(np.radians(s.hfov_deg) / 2) * ((2 * (np.arange(s.width_px) + 0.5) / s.width_px) - 1)
        v = np.tan(np.radians(s.vfov_deg) / 2) * (1 - (2 * (np.arange(s.height_px) + 0.5) / s.height_px))
        uu, vv = np.meshgrid(u, v)
        # Unnormalised directions with unit length along the optical axis (-z in
        # MuJoCo's camera frame): mj_multiRay then returns z-depth directly.
        self._dirs_cam = np.stack([uu, vv, -np.ones_like(uu)], axis=-1).reshape(-1, 3)
        n = self._dirs_cam.shape[0]
        self._geomid = np.zeros(n, dtype=np.int32)
        self._dist = np.zeros(n, dtype=np.float64)
        # Longest ray length (in units of the direction vectors) still worth tracing.
        self._cutoff = float(s.max_range_m * np.linalg.norm(self._dirs_cam, axis=1).max())

    def capture(self, data: mujoco.MjData) -> np.ndarray:
        """Depth image (height_px, width_px) float32 in metres, 0 = no reading."""
        rot = data.cam_xmat[self.cam_id].reshape(3, 3)
        vec = self._dirs_cam @ rot.T
        mujoco.mj_multiRay(
            self.model, data, data.cam_xpos[self.cam_id], vec.reshape(-1), _RAY_GEOMGROUP, 1, -1,
            self._geomid, self._dist, None, self._dist.size, self._cutoff,
        )
        depth = self._dist
        # A ray that hits nothing reads -1 (and geom -1), below the range's lower end (> 0): the range
        # test alone keeps exactly the hits in range.
        valid = (depth >= self.spec.min_range_m) & (depth <= self.spec.max_range_m)
        out = np.where(valid, depth, 0.0).astype(np.float32)
        return out.reshape(self.spec.height_px, self.spec.width_px)


@dataclass(frozen=True)
class ImuSpec:
    """Noise and range of the 6-axis IMU.

    Ranges are > 0 and noise is >= 0, all at most ``MAX_IMU_RANGE``; a noise may not exceed its range.

    Attributes:
        gyro_noise_std_rad_s: Standard deviation of white noise on each gyro axis (rad/s).
        accel_noise_std_mps2: Standard deviation of white noise on each accelerometer axis (m/s^2).
        gyro_range_rad_s: Saturation of the gyro (rad/s), as on a real MEMS part (+-2000 deg/s).
        accel_range_mps2: Saturation of the accelerometer (m/s^2), +-16 g.
    """

    gyro_noise_std_rad_s: float = field(default=0.01, metadata=bounds(ge=0, le=MAX_IMU_RANGE))
    accel_noise_std_mps2: float = field(default=0.1, metadata=bounds(ge=0, le=MAX_IMU_RANGE))
    gyro_range_rad_s: float = field(default=34.9, metadata=bounds(gt=0, le=MAX_IMU_RANGE))
    accel_range_mps2: float = field(default=156.9, metadata=bounds(gt=0, le=MAX_IMU_RANGE))

    def __post_init__(self) -> None:
        validate_fields(self)
        # Noise beyond full scale would only saturate every reading.
        for noise, full_scale in (("gyro_noise_std_rad_s", "gyro_range_rad_s"),
                                  ("accel_noise_std_mps2", "accel_range_mps2")):
            if getattr(self, noise) > getattr(self, full_scale):
                raise ValueError(f"{noise}={getattr(self, noise)!r} exceeds {full_scale}="
                                 f"{getattr(self, full_scale)!r}; allowed: at most the range")

    @property
    def bounds(self) -> np.ndarray:
        """Per-channel saturation: 3 gyro axes then 3 accelerometer axes."""
        return np.array([self.gyro_range_rad_s] * 3 + [self.accel_range_mps2] * 3, dtype=np.float32)


class Imu:
    """Noisy, saturating reading of MuJoCo's gyro and accelerometer at the chassis centre.

    The reading is in the body frame: gyro x/y/z (rad/s) then specific force
    x/y/z (m/s^2), which reads +9.81 on z when the robot stands level.
    """

    def __init__(self, spec: ImuSpec | None = None):
        self.spec = spec or ImuSpec()
        self._noise = np.array(
            [self.spec.gyro_noise_std_rad_s] * 3 + [self.spec.accel_noise_std_mps2] * 3
        )
        self._bounds = self.spec.bounds.astype(np.float64)
        self._low = -self._bounds

    def read(self, gyro: np.ndarray, accel: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One sample from true values ``gyro``/``accel``, noise drawn from ``rng``."""
        raw = np.concatenate([gyro, accel]) + self._noise * rng.standard_normal(6)
        # np.clip's own arithmetic (max with the low bound, then min with the high one, NaN kept), without
        # its Python wrappers (a few us a reading)
        return np.minimum(np.maximum(raw, self._low), self._bounds).astype(np.float32)
