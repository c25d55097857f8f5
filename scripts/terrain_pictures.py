"""The picture of every terrain kind in docs/terrains.md (docs/figures/terrains.png).

Run: MUJOCO_GL=egl .venv/bin/python scripts/terrain_pictures.py [--out docs/figures/terrains.png]
Each panel is the chase camera during one scripted episode (seed 0) on a preset, at the step
where the chassis is most tilted: the moment the obstacle is being crossed.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import imageio.v2 as imageio  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image, ImageDraw  # noqa: E402

import flipper_rl  # noqa: E402
from flipper_rl.control.reference import ScriptedController  # noqa: E402

PANELS = ("standard", "stairs-down", "curb-up", "curb-down", "ramp-up", "ramp-down", "mixed", "mixed-heldout")


def most_tilted_frame(name: str, width: int, height: int) -> np.ndarray:
    env = gym.make(flipper_rl.TERRAIN_ENV_ID, terrain=name, render_mode="rgb_array", render_width=width,
                   render_height=height)
    controller = ScriptedController()
    obs, info = env.reset(seed=0)
    best, frame = -1.0, env.render()
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(controller.act(obs, env.unwrapped))
        if abs(info["pitch_rad"]) > best:
            best, frame = abs(info["pitch_rad"]), env.render()
        if terminated or truncated:
            break
    env.close()
    image = Image.fromarray(frame)
    ImageDraw.Draw(image).text((8, 8), name, fill=(255, 255, 255))
    return np.asarray(image)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("docs/figures/terrains.png"))
    args = parser.parse_args()
    frames = [most_tilted_frame(name, 400, 260) for name in PANELS]
    rows = [np.concatenate(frames[i:i + 4], axis=1) for i in range(0, len(frames), 4)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(args.out, np.concatenate(rows, axis=0))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
