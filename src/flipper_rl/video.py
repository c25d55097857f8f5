"""Videos of an episode: chase camera with the two depth images beside it."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np

from flipper_rl import ENV_ID
from flipper_rl.evaluation import EpisodeResult, run_episode


def record_episode(controller, out_path: str | Path, seed: int = 0, env_kwargs: dict | None = None,
                   width: int = 640, height: int = 480) -> EpisodeResult:
    """Run one episode and write it to ``out_path`` (.mp4 or .gif).

    Frames are taken at every IMU sample inside a control step (16 per
    simulated second by default), so the video plays in real time.
    """
    out_path = Path(out_path)
    if out_path.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"video path {str(out_path)!r} must end in .mp4 or .gif")
    env = gym.make(ENV_ID, render_mode="rgb_array", render_width=width, render_height=height,
                   **(env_kwargs or {}))
    base = env.unwrapped
    fps = base.imu_samples_per_step / base.control_dt_s
    frames: list[np.ndarray] = []

    def grab(e) -> None:
        chase = e._renderer.chase(e.model, e.data)
        front, back = e.depth_images()
        frames.append(np.concatenate([chase, e._renderer.depth_panel(front, back)], axis=1))

    base.substep_hook = grab
    result = run_episode(env, controller, seed)
    env.close()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    if out_path.suffix.lower() == ".gif":
        imageio.mimsave(out_path, frames[::2], duration=2 / fps, loop=0)
    else:
        # Width and height must be even for H.264; 640 + panel width is made even here.
        frames = [f[: f.shape[0] // 2 * 2, : f.shape[1] // 2 * 2] for f in frames]
        imageio.mimsave(out_path, frames, fps=fps, codec="libx264", quality=7, macro_block_size=1)
    return result
