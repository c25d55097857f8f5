"""The ``flipper-rl`` command line."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from flipper_rl.cli.common import MapOpt, RobotOpt, fail
from flipper_rl.cli.common import robot_kwargs as _robot_kwargs

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Learned flipper control for a tracked wheelchair on stairs (MuJoCo + Gymnasium).")
bench_app = typer.Typer(no_args_is_help=True, help="Speed benchmarks (JSON with --json).")
app.add_typer(bench_app, name="bench")


def _terrain(terrain: str, rise_m, tread_m, num_steps, friction) -> tuple[str, dict]:
    """(env id, env kwargs) for the terrain options; overrides apply to a preset.

    A flight up runs on ``FlipperStairs-v0`` (150 steps, the published figures), every other
    kind on ``FlipperTerrain-v0`` (400 steps: a mixed course is several flights long).
    """
    from flipper_rl.sim.terrain.catalogue import TERRAINS, env_id_for, with_overrides

    if terrain not in TERRAINS:
        fail(f"--terrain {terrain!r} is not known; allowed: {', '.join(TERRAINS)} (flipper-rl terrains lists them)")
    try:
        spec = with_overrides(terrain, rise_m=rise_m, tread_m=tread_m, num_steps=num_steps, friction=friction)
    except ValueError as exc:
        fail(str(exc).replace("rise_m", "--rise-m").replace("tread_m", "--tread-m")
             .replace("num_steps", "--num-steps").replace("friction", "--friction"))
    return env_id_for(terrain), {"terrain": spec}


PassengerOpt = Annotated[float | None, typer.Option(help="Passenger mass (kg), 0.1-200 (default: the robot's).")]
PassengerComOpt = Annotated[float | None, typer.Option(help="Passenger's centre of mass above the seat (m).")]
RandomizationOpt = Annotated[str | None, typer.Option(help="Domain randomisation preset[:split], e.g. "
                                                           "full:heldout, sensors, passenger:train.")]
MismatchOpt = Annotated[bool, typer.Option("--allow-robot-mismatch", help="Run a learned policy on another "
                                                                          "robot than it was trained on.")]
OutsideRangeOpt = Annotated[bool, typer.Option("--allow-passenger-outside-range", help="Run a --passenger-kg "
                                                                                   "outside the robot's range_kg.")]


def _controller_factory(policy: str, env_id: str | None = None, robot: str | None = None,
                        allow_robot_mismatch: bool = False, robot_map: str | None = None):
    """(controller factory, env kwargs it needs); a policy that cannot be loaded is a clear error."""
    from flipper_rl import ENV_ID
    from flipper_rl.agents.policies.load import controller_factory
    from flipper_rl.control.deployed import is_exported
    from flipper_rl.control.reference import REFERENCE_CONTROLLERS
    from flipper_rl.storage import CheckpointError

    if is_exported(policy):  # an exported model: through the on-robot runtime
        return _deployed_factory(policy, robot, allow_robot_mismatch, robot_map)
    try:  # (an exported model with +guard too, behind the guard: controller_factory)
        return controller_factory(policy, env_id or ENV_ID, robot, allow_robot_mismatch, robot_map)
    except (FileNotFoundError, CheckpointError) as exc:
        from flipper_rl.agents.policies.load import shipped_policies

        fail(f"--policy {policy!r}: {exc}. Allowed: {', '.join([*REFERENCE_CONTROLLERS, *shipped_policies()])}, "
             "a run directory or a checkpoint file")
    except (ValueError, RuntimeError) as exc:
        fail(f"--policy {policy!r}: {exc}")


def _with_needs(needs: dict, env_kwargs: dict, allow_outside_range: bool = False) -> dict:
    """The options' env keywords plus those the controller needs, refused where they disagree or where
    --passenger-kg is outside the range of the robot that gives (unless --allow-passenger-outside-range)."""
    from flipper_rl.sim.robot_description import load_robot
    from flipper_rl.sim.robot_passenger import check_passenger_kg
    from flipper_rl.validation import with_needs

    try:
        merged = with_needs(needs, env_kwargs, "the options")
    except ValueError as exc:
        fail(f"--policy: {exc}")
    try:
        if "passenger_kg" in merged:
            check_passenger_kg(load_robot(merged.get("robot"), merged.get("robot_map")), merged["passenger_kg"],
                               allow_outside_range=allow_outside_range, name="--passenger-kg")
    except ValueError as exc:
        fail(str(exc))
    return merged


def _home_env_id(factory, env_id: str) -> str:
    """``env_id``, or the passenger chair's id for a policy trained there (its robot, levers and 1.25 ms step):
    without --env, a controller runs where it learned when that is the chair that carries a person."""
    from flipper_rl import PASSENGER_ENV_ID

    controller = factory(0)
    controller = getattr(controller, "inner", controller)  # behind the tip-over guard: the guarded one
    runtime = getattr(controller, "runtime", None)  # an exported model: its contract names the id
    trained = runtime.contract.raw.get("env_id") if runtime is not None else getattr(
        getattr(controller, "policy", None), "env_id", None)
    return PASSENGER_ENV_ID if trained == PASSENGER_ENV_ID else env_id


def _deployed_factory(model_dir: str, robot: str | None, allow_robot_mismatch: bool, robot_map: str | None = None):
    """An exported model as a controller through :mod:`flipper_rl.deploy` (the env's own sensor grid as
    raw messages), refusing another robot than its contract's unless allowed."""
    from flipper_rl.control.deployed import deployed_factory
    from flipper_rl.deploy import ContractError

    try:
        return deployed_factory(model_dir, robot, allow_robot_mismatch, robot_map)
    except ContractError as exc:
        fail(f"--policy {model_dir!r}: {exc}")
    except ValueError as exc:  # another robot than the contract's
        fail(f"--policy {exc}")


@app.command("eval")
def eval_cmd(
    policy: Annotated[str, typer.Option(help="scripted | flat | paper-posture | random | pretrained | a run "
                                             "directory or checkpoint file")] = "scripted",
    episodes: Annotated[int, typer.Option(min=1, help="Number of seeded episodes.")] = 20,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the first episode (episode i uses seed + i).")] = 0,
    terrain: Annotated[str, typer.Option(help="A terrain name (flipper-rl terrains lists them): standard, heldout, "
                                              "stairs-down, curb-up, ramp-random, mixed, mixed-heldout, ...")
                       ] = "standard",
    rise_m: Annotated[float | None, typer.Option(help="Override the rise of every step (m).")] = None,
    tread_m: Annotated[float | None, typer.Option(help="Override the tread (m).")] = None,
    num_steps: Annotated[int | None, typer.Option(help="Override the number of steps.")] = None,
    friction: Annotated[float | None, typer.Option(help="Override the friction coefficient.")] = None,
    env: Annotated[str | None, typer.Option(help="Another Gymnasium env id (e.g. Pendulum-v1), for trained "
                                                 "policies.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON summary as the last line.")] = False,
    robot: RobotOpt = None,
    robot_map: MapOpt = None,
    passenger_kg: PassengerOpt = None,
    passenger_com_m: PassengerComOpt = None,
    randomization: RandomizationOpt = None,
    allow_robot_mismatch: MismatchOpt = False,
    allow_passenger_outside_range: OutsideRangeOpt = False,
) -> None:
    """Evaluate a controller over seeded episodes and print a table (and JSON)."""
    from flipper_rl import FLIPPER_ENV_IDS
    from flipper_rl.control.eval_table import format_table
    from flipper_rl.control.evaluation import evaluate

    flipper_envs = FLIPPER_ENV_IDS
    if env is None or env in flipper_envs:
        env_id, terrain_kwargs = _terrain(terrain, rise_m, tread_m, num_steps, friction)
        env_id = env or env_id
        where = f"{terrain} ({env_id})"
    else:
        if terrain != "standard" or any(v is not None for v in (rise_m, tread_m, num_steps, friction)):
            fail(f"--terrain/--rise-m/--tread-m/--num-steps/--friction apply to the flipper envs, not --env {env}")
        env_id, where, terrain_kwargs = env, env, {}
    robot_kwargs = _robot_kwargs(robot, passenger_kg, passenger_com_m, randomization, robot_map)
    if robot_kwargs and env_id not in flipper_envs:
        fail(f"--robot/--map/--passenger-kg/--passenger-com-m/--randomization apply to the flipper envs, not --env "
             f"{env}")
    factory, needs = _controller_factory(policy, env_id, robot, allow_robot_mismatch, robot_map)
    if env is None:
        env_id = _home_env_id(factory, env_id)
        where = f"{terrain} ({env_id})"
    env_kwargs = _with_needs(needs, {**terrain_kwargs, **robot_kwargs}, allow_passenger_outside_range)
    try:
        summary, _ = evaluate(factory, episodes, seed, env_kwargs, progress=True, env_id=env_id)
    except ValueError as exc:
        fail(str(exc))
    summary = {"policy": policy, "env": env_id, "terrain": terrain if env_id in flipper_envs else None,
               "robot": env_kwargs.get("robot", "b-free") if env_id in flipper_envs else None,
               # a URDF robot's map beside it, so the summary names the robot it ran (absent otherwise: as before)
               **({"robot_map": env_kwargs["robot_map"]} if "robot_map" in env_kwargs else {}), **summary}
    physics_dt_s = None
    if env_id in flipper_envs:  # the step the episodes ran at: asked for, else the env id's registered one
        import gymnasium as gym

        physics_dt_s = env_kwargs.get("physics_dt_s", gym.spec(env_id).kwargs.get("physics_dt_s", 0.0025))
    typer.echo(format_table(summary, f"{policy} on {where}", physics_dt_s))
    if as_json:
        typer.echo(json.dumps(summary))


@app.command()
def video(
    policy: Annotated[str, typer.Option(help="Controller, as for eval.")] = "scripted",
    out: Annotated[Path, typer.Option(help="Output .mp4 or .gif.")] = Path("climb.mp4"),
    seed: Annotated[int, typer.Option(help="Episode seed.")] = 0,
    terrain: Annotated[str, typer.Option(help="A terrain name, as for eval (flipper-rl terrains).")] = "standard",
    rise_m: Annotated[float | None, typer.Option()] = None,
    tread_m: Annotated[float | None, typer.Option()] = None,
    num_steps: Annotated[int | None, typer.Option()] = None,
    friction: Annotated[float | None, typer.Option()] = None,
    width: Annotated[int, typer.Option(min=64, max=1920, help="Chase-camera width (px).")] = 640,
    height: Annotated[int, typer.Option(min=48, max=1080, help="Chase-camera height (px).")] = 480,
    speedup: Annotated[int, typer.Option(min=1, max=64, help="Play N times faster (every N-th frame).")] = 1,
    robot: RobotOpt = None,
    robot_map: MapOpt = None,
    passenger_kg: PassengerOpt = None,
    passenger_com_m: PassengerComOpt = None,
    randomization: RandomizationOpt = None,
    allow_robot_mismatch: MismatchOpt = False,
    allow_passenger_outside_range: OutsideRangeOpt = False,
) -> None:
    """Write a video of one episode: chase camera with both depth images beside it."""
    from flipper_rl.control.video import record_episode

    env_id, terrain_kwargs = _terrain(terrain, rise_m, tread_m, num_steps, friction)
    robot_kwargs = _robot_kwargs(robot, passenger_kg, passenger_com_m, randomization, robot_map)
    factory, needs = _controller_factory(policy, env_id, robot, allow_robot_mismatch, robot_map)
    env_id = _home_env_id(factory, env_id)
    env_kwargs = _with_needs(needs, {**terrain_kwargs, **robot_kwargs}, allow_passenger_outside_range)
    controller = factory(seed)
    try:
        result = record_episode(controller, out, seed=seed, env_kwargs=env_kwargs, width=width, height=height,
                                env_id=env_id, speedup=speedup)
    except (ValueError, OSError) as exc:
        fail(str(exc))
    outcome = "reached the goal" if result.success else "flipped over" if result.flipped else "did not finish"
    typer.echo(f"wrote {out}: {policy} {outcome} in {result.steps * 0.25:.2f} s simulated "
               f"(climbed {result.climbed_fraction:.0%})")


@app.command()
def terrains(
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object of every terrain as the last line.")
                       ] = False,
) -> None:
    """List every terrain name --terrain accepts, with its kind, split and a one-line description."""
    from flipper_rl.sim.terrain.catalogue import TERRAINS

    width = max(map(len, TERRAINS))
    for name, entry in TERRAINS.items():
        split = entry.split if entry.random else "preset"
        typer.echo(f"{name:<{width}}  {entry.kind:<11}  {split:<7}  {entry.description}")
    if as_json:
        typer.echo(json.dumps({name: entry.to_json() for name, entry in TERRAINS.items()}))


def _register_training() -> None:
    """Mount the learning commands (train, plot, bench update) from the training package."""
    from flipper_rl.cli.bench import register as register_bench
    from flipper_rl.cli.deploy import register as register_deploy
    from flipper_rl.cli.export import register as register_export
    from flipper_rl.cli.robots import register as register_robots
    from flipper_rl.cli.robustness import register as register_robustness
    from flipper_rl.cli.train import register

    register(app, bench_app)
    register_bench(bench_app)
    register_robustness(app)
    register_robots(app)
    register_export(app, bench_app)
    register_deploy(app)


_register_training()


def main() -> None:  # pragma: no cover - console entry
    app(prog_name="flipper-rl")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
