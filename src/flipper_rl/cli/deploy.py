"""Command-line hooks: ``record`` (an episode of an exported policy as a ROS 2 bag) and ``replay`` (the
runtime over a bag, offline).

Mount them with :func:`register`. Each command imports what it runs (MuJoCo, rosbags, ONNX Runtime) when
it runs, so that ``flipper-rl --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from flipper_rl.cli.common import fail

HfovOpt = Annotated[float | None, typer.Option(help="The depth cameras' horizontal field of view (deg).")]
VfovOpt = Annotated[float | None, typer.Option(help="The depth cameras' vertical field of view (deg).")]


def _size(camera: str) -> tuple[int, int]:
    """(width, height) of ``--camera WxH``."""
    try:
        width, height = (int(v) for v in camera.lower().split("x"))
    except ValueError:
        fail(f"--camera {camera!r}: give WIDTHxHEIGHT in pixels, e.g. 424x240")
    return width, height


def _describe(cam, source: str) -> str:
    """One camera model of a replay and where it came from, for the user."""
    if cam is None:
        return "no image in the bag"
    centre = "" if cam.cx_px is None and cam.cy_px is None else \
        ", principal point ({:g}, {:g}) px".format(*cam.principal_point_px)
    where = ("from --hfov-deg/--vfov-deg" if source == "fov_deg" else f"from {source}" if source.startswith("/")
             else source)  # a camera_info topic, or the policy's grid
    return f"{cam.width_px} x {cam.height_px} px, {cam.hfov_deg:g} x {cam.vfov_deg:g} deg{centre}, {where}"


def _new_bag(out: str) -> None:
    """Refuse an ``--out`` that is not a new bag folder (nothing is written), naming ``--out``."""
    from flipper_rl.integrations.ros2 import check_new_bag
    from flipper_rl.storage import StorageError

    try:
        check_new_bag(out)
    except (StorageError, ValueError) as exc:
        fail(f"--out {out!r}: {exc}")


def register(app: typer.Typer) -> None:
    """Add ``record`` and ``replay`` to ``app``."""

    @app.command("record")
    def record_cmd(
        model: Annotated[Path, typer.Option(help="An exported model folder (flipper-rl export).")],
        out: Annotated[str, typer.Option(help="The bag folder to create (it must not exist).")],
        terrain: Annotated[str, typer.Option(help="A terrain name (flipper-rl terrains lists them).")] = "standard",
        seed: Annotated[int, typer.Option(min=0, help="The episode's seed.")] = 0,
        camera: Annotated[str | None, typer.Option(help="The robot's depth cameras, WIDTHxHEIGHT px (default "
                                                        "424x240, a RealSense D435), uint16 mm.")] = None,
        hfov_deg: HfovOpt = None,
        vfov_deg: VfovOpt = None,
        policy_grid: Annotated[bool, typer.Option("--policy-grid", help="Record the policy's own 34 x 34 float "
                                                                        "metre grid instead (parity mode).")] = False,
        storage: Annotated[str, typer.Option(help="mcap or sqlite3.")] = "mcap",
        max_steps: Annotated[int | None, typer.Option(min=1, help="Cut the episode short after N steps.")] = None,
    ) -> None:
        """Record one episode of an exported policy driving the simulated robot as a ROS 2 bag (raw sensor
        topics and the runtime's commands)."""
        from flipper_rl.sim.terrain.catalogue import TERRAINS

        if terrain not in TERRAINS:
            fail(f"--terrain {terrain!r} is not known; allowed: {', '.join(TERRAINS)}")
        if storage not in ("mcap", "sqlite3"):
            fail(f"--storage {storage!r}; allowed: mcap, sqlite3")
        if policy_grid and (camera or hfov_deg or vfov_deg):
            fail("--policy-grid records the policy's grid: give it without --camera/--hfov-deg/--vfov-deg")
        _new_bag(out)
        from flipper_rl.deploy import ContractError
        from flipper_rl.integrations.ros2 import message_counts, record_episode
        from flipper_rl.sim.sensors import RobotCameraSpec
        from flipper_rl.storage import StorageError

        spec = None
        if not policy_grid:
            ROBOT_CAMERA = RobotCameraSpec()  # noqa: N806  (the defaults: a RealSense D435's 424 x 240 mode)
            width, height = _size(camera) if camera else (ROBOT_CAMERA.width_px, ROBOT_CAMERA.height_px)
            try:
                spec = RobotCameraSpec(width_px=width, height_px=height,
                                       hfov_deg=ROBOT_CAMERA.hfov_deg if hfov_deg is None else hfov_deg,
                                       vfov_deg=ROBOT_CAMERA.vfov_deg if vfov_deg is None else vfov_deg)
            except ValueError as exc:
                fail(f"--camera/--hfov-deg/--vfov-deg: {exc}")
        env_kwargs = {} if max_steps is None else {"max_episode_steps": max_steps}
        try:
            result, commands = record_episode(model, out, terrain, seed, spec, env_kwargs, storage)
        except StorageError as exc:
            fail(f"--out {out!r}: {exc}")
        except (ContractError, ValueError) as exc:
            fail(str(exc))
        outcome = "reached the goal" if result.success else "flipped over" if result.flipped else "did not finish"
        statuses = {s: sum(c.status == s for c in commands) for s in ("ok", "hold", "safe")}
        typer.echo(f"{terrain}, seed {seed}: {outcome} in {result.steps} steps; statuses "
                   + ", ".join(f"{s} {n}" for s, n in statuses.items()))
        counts = message_counts(out)
        typer.echo(f"wrote {out} ({storage}): {sum(counts.values())} messages")
        for topic, n in counts.items():
            typer.echo(f"  {topic}: {n}")

    @app.command("replay")
    def replay_cmd(
        bag: Annotated[Path, typer.Option(help="A rosbag2 folder (or .mcap / .db3 file).")],
        model: Annotated[Path, typer.Option(help="An exported model folder (flipper-rl export).")],
        out: Annotated[str | None, typer.Option(help="Write a new bag: the input's messages and the replayed "
                                                     "commands (/flipper_rl/replay_command).")] = None,
        hfov_deg: Annotated[float | None, typer.Option(help="Override the depth cameras' horizontal field of view "
                                                           "(deg; default: from the bag's camera_info).")] = None,
        vfov_deg: Annotated[float | None, typer.Option(help="Override the depth cameras' vertical field of view "
                                                           "(deg; default: from the bag's camera_info).")] = None,
    ) -> None:
        """Run an exported policy's runtime over a bag's sensor messages and compare with its recorded
        commands. The cameras' intrinsics come from the bag's camera_info topics, or --hfov-deg/--vfov-deg."""
        if (hfov_deg is None) != (vfov_deg is None):
            fail("give both --hfov-deg and --vfov-deg (or neither: the intrinsics from the bag's camera_info)")
        if not bag.exists():
            fail(f"--bag {bag}: no such bag")
        if out is not None:
            _new_bag(out)
        from rosbags.rosbag2 import ReaderError

        from flipper_rl.deploy import ContractError
        from flipper_rl.integrations.ros2 import bag_cameras, compare_commands, read_messages, replay
        from flipper_rl.storage import StorageError

        fov = None if hfov_deg is None else (hfov_deg, vfov_deg)
        try:
            for side, (cam, source) in bag_cameras(bag, model, fov_deg=fov).items():
                typer.echo(f"{side} camera: {_describe(cam, source)}")
            commands = replay(bag, model, out, fov_deg=fov)
            recorded = list(read_messages(bag, kinds=("command",)))
        except StorageError as exc:
            fail(f"--out {out!r}: {exc}")
        except (ContractError, ReaderError, FileNotFoundError, ValueError) as exc:
            fail(str(exc))
        statuses = {s: sum(c.status == s for c in commands) for s in ("ok", "hold", "safe")}
        typer.echo(f"{len(commands)} steps; statuses " + ", ".join(f"{s} {n}" for s, n in statuses.items()))
        if recorded:
            cmp = compare_commands(recorded, commands)
            diff = "n/a" if cmp["max_abs_diff"] is None else f"{cmp['max_abs_diff']:.3g}"
            typer.echo(f"recorded commands: {len(recorded)}, matched {cmp['matched']}; max abs difference {diff}; "
                       f"status mismatches {cmp['status_mismatches']}")
        else:
            typer.echo("the bag holds no recorded commands (/flipper_rl/command)")
        if out is not None:
            typer.echo(f"wrote {out}")
