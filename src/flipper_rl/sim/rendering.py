"""Pictures for people: the chase camera and a false-colour view of the depth images.

Training never renders (depth comes from ray casting); this module is only
for ``render_mode``, videos and docs. MuJoCo's renderer needs an OpenGL
context: headless, MUJOCO_GL=egl (or osmesa), which importing :mod:`flipper_rl` sets
on a headless Linux machine where it is unset. The renderer is created on
first use, so environments that never render never need OpenGL.
"""

from __future__ import annotations

import matplotlib
import mujoco
import numpy as np

from flipper_rl.depth_codec import DEPTH_MAX_M


def depth_to_rgb(depth_m: np.ndarray, scale: int = 6) -> np.ndarray:
    """Colour a depth image (near = bright), "no reading" pixels black, upscaled ``scale`` x."""
    cmap = matplotlib.colormaps["magma_r"]
    norm = np.clip(depth_m / DEPTH_MAX_M, 0.0, 1.0)
    rgb = (cmap(norm)[..., :3] * 255).astype(np.uint8)
    rgb[depth_m <= 0.0] = 0
    return np.kron(rgb, np.ones((scale, scale, 1), dtype=np.uint8))


class SceneRenderer:
    """Lazily created MuJoCo renderer for the chase camera."""

    def __init__(self, width: int = 640, height: int = 480):
        self.width, self.height = width, height
        self._renderer: mujoco.Renderer | None = None
        self._model: mujoco.MjModel | None = None
        # The robot is built from its collision geoms (group 3); show them, and
        # hide the 1 cm stair-edge rounding (group 2), which only flickers.
        self._option = mujoco.MjvOption()
        self._option.geomgroup[2] = 0
        self._option.geomgroup[3] = 1

    def chase(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """RGB image (height, width, 3) uint8 from the robot's chase camera."""
        if self._renderer is None or self._model is not model:
            self.close()
            self._renderer = mujoco.Renderer(model, self.height, self.width)
            self._model = model
        self._renderer.update_scene(data, camera="chase", scene_option=self._option)
        return self._renderer.render().copy()

    def depth_panel(self, front_m: np.ndarray, back_m: np.ndarray, height: int | None = None
                    ) -> np.ndarray:
        """Front and back depth images stacked vertically, ``height`` pixels tall (default: the
        chase image's height), with a gap between them."""
        height = height or self.height
        scale = max(1, (height - 8) // (2 * front_m.shape[0]))
        f, b = depth_to_rgb(front_m, scale), depth_to_rgb(back_m, scale)
        panel = np.full((height, f.shape[1] + 8, 3), 30, dtype=np.uint8)
        panel[4 : 4 + f.shape[0], 4 : 4 + f.shape[1]] = f
        top = height - 4 - b.shape[0]
        panel[top : top + b.shape[0], 4 : 4 + b.shape[1]] = b
        return panel

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            self._model = None
