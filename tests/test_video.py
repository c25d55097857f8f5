"""record_episode refuses an output it cannot write before it simulates anything."""

from __future__ import annotations

import os
import sys

import pytest
from typer.testing import CliRunner

import flipper_rl.control.video as video
from flipper_rl.control.video import record_episode


class EnvBuilt(Exception):
    """Raised by the patched gym.make: the check came too late."""


@pytest.fixture()
def no_env(monkeypatch):
    """Make building the env fail loudly: the output check must come first."""
    def make(*args, **kwargs):
        raise EnvBuilt("gym.make was called before the output path was checked")

    monkeypatch.setattr(video.gym, "make", make)


def _unwritable_paths(tmp_path):
    a_file = tmp_path / "some_file.txt"
    a_file.write_text("not a folder")
    a_folder = tmp_path / "folder.mp4"
    a_folder.mkdir()
    paths = {"parent is a file": a_file / "x.mp4", "path is a folder": a_folder}
    if sys.platform.startswith("linux"):
        paths["/proc"] = "/proc/x.mp4"
    if os.name == "posix" and os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        paths["read-only folder"] = locked / "x.gif"
    return paths


def test_unwritable_outputs_fail_before_the_env_is_built(tmp_path, no_env):
    for why, path in _unwritable_paths(tmp_path).items():
        with pytest.raises(ValueError, match="cannot write video to") as exc:
            record_episode(None, path)
        message = str(exc.value)
        assert str(path) in message and "Errno" in message and "\n" not in message, (why, message)


def test_a_writable_output_is_probed_without_leaving_a_file(tmp_path, no_env):
    new = tmp_path / "new" / "deeper" / "x.mp4"
    with pytest.raises(EnvBuilt):
        record_episode(None, new)
    assert new.parent.is_dir() and not new.exists(), "folder made, probe file removed"
    old = tmp_path / "old.gif"
    old.write_bytes(b"previous video")
    with pytest.raises(EnvBuilt):
        record_episode(None, old)
    assert old.read_bytes() == b"previous video", "an existing file is left as it was"


def test_wrong_suffix_is_refused(tmp_path, no_env):
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        record_episode(None, tmp_path / "x.avi")


def test_a_chase_image_too_short_for_the_depth_panel_is_refused(tmp_path):
    """The two 34-px depth images beside the chase image need 42 px; it failed mid-episode."""
    with pytest.raises(ValueError, match="height=40"):
        record_episode(None, tmp_path / "x.mp4", height=40)


def test_cli_reports_an_unwritable_output_in_one_line(tmp_path, no_env):
    from flipper_rl.cli.app import app

    a_file = tmp_path / "some_file.txt"
    a_file.write_text("")
    result = CliRunner().invoke(app, ["video", "--out", str(a_file / "x.mp4")])
    assert result.exit_code == 2, result.output
    assert "cannot write video to" in result.output and "Traceback" not in result.output


def test_speedup_keeps_every_nth_frame_of_any_terrain(tmp_path):
    import imageio.v2 as imageio

    import flipper_rl
    from flipper_rl.control.reference import ScriptedController

    counts = {}
    for speedup in (1, 4):
        out = tmp_path / f"x{speedup}.gif"
        result = record_episode(ScriptedController(), out, seed=0, env_kwargs={"terrain": "curb-down"},
                                width=64, height=48, env_id=flipper_rl.TERRAIN_ENV_ID, speedup=speedup)
        assert result.success and result.terrain_kind == "curb"
        counts[speedup] = len(imageio.mimread(out, memtest=False))
    samples = result.steps * 4  # IMU samples (frames grabbed) in the episode
    assert counts[1] == len(range(0, samples, 2)) and counts[4] == len(range(0, samples, 8))
    with pytest.raises(ValueError, match="speedup"):
        record_episode(None, tmp_path / "y.gif", speedup=0)
