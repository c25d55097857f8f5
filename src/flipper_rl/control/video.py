"""Videos of an episode: chase camera with the two depth images beside it."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np

from flipper_rl import ENV_ID
from flipper_rl.control.evaluation import EpisodeResult, run_episode
from flipper_rl.storage import atomic_path
from flipper_rl.validation import check_number


def record_episode(controller, out_path: str | Path, seed: int = 0, env_kwargs: dict | None = None,
                   width: int = 640, height: int = 480, env_id: str = ENV_ID, speedup: int = 1) -> EpisodeResult:
    """Run one episode and write it to ``out_path`` (.mp4 or .gif).

    Frames are taken at every IMU sample inside a control step (16 per
    simulated second by default), so the video plays in real time; ``speedup`` N keeps every
    N-th frame, so it plays N times faster (a short GIF of a long course).

    Raises:
        ValueError: Before any simulation, when ``out_path`` has another suffix or cannot be
            written (naming the path and the OS's reason), or an env argument is bad.
        StorageError: Writing the video failed after all (a full disk), naming the path and the reason.
    """
    out_path = Path(out_path)
    if out_path.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"video path {str(out_path)!r} must end in .mp4 or .gif")
    _check_writable(out_path)
    env = gym.make(env_id, render_mode="rgb_array", render_width=width, render_height=height,
                   **(env_kwargs or {}))
    base = env.unwrapped
    # The depth panel beside the chase image stacks the two depth images in its height; each
    # must fit at least once (they overlap below twice their height plus margins).
    check_number("height", height, ge=base.camera_spec.height_px + 8, integer=True)
    speedup = check_number("speedup", speedup, ge=1, le=64, integer=True)
    fps = base.imu_samples_per_step / base.control_dt_s
    frames: list[np.ndarray] = []

    def grab(e) -> None:
        chase = e._renderer.chase(e.model, e.data)
        front, back = e.depth_images()
        frames.append(np.concatenate([chase, e._renderer.depth_panel(front, back)], axis=1))

    base.substep_hook = grab
    result = run_episode(env, controller, seed)
    env.close()
    # Written beside the output and moved over it at the end: a failure (a full disk) leaves the
    # previous video, not a truncated one, and no temporary file.
    with atomic_path(out_path, "video", keep_suffix=True) as tmp:
        if out_path.suffix.lower() == ".gif":
            imageio.mimsave(tmp, frames[:: 2 * speedup], duration=2 / fps, loop=0)
        else:
            # Width and height must be even for H.264; 640 + panel width is made even here.
            frames = [f[: f.shape[0] // 2 * 2, : f.shape[1] // 2 * 2] for f in frames[::speedup]]
            imageio.mimsave(tmp, frames, fps=fps, codec="libx264", quality=7, macro_block_size=1)
    return result


def _check_writable(out_path: Path) -> None:
    """Create ``out_path``'s folder and open the file for writing once, so that a path that
    cannot be written fails now and not after the whole episode has been rendered.

    Raises:
        ValueError: One line naming the path and the OS's reason.
    """
    try:
        existed = out_path.exists()
        out_path.parent.mkdir(parents=True, exist_ok=True)
        with open(out_path, "ab"):  # append: an existing file is left as it is until the end
            pass
    except OSError as exc:
        raise ValueError(f"cannot write video to {out_path}: {exc}") from None
    if not existed:
        out_path.unlink()  # no empty video left behind if the episode fails
