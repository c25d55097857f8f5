"""``flipper-rl bench env``: env control steps/s against physics alone, and N envs against one.

Mount it with :func:`register`; ``bench update`` and ``bench deploy`` are mounted beside their packages'
commands.
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from flipper_rl.cli.common import MapOpt, RobotOpt, fail, robot_kwargs


def register(bench_app: typer.Typer) -> None:
    """Add ``env`` to ``bench_app``."""

    @bench_app.command("env")
    def bench_env_cmd(
        steps: Annotated[int, typer.Option(min=50, help="Control steps per timed block.")] = 600,
        repeats: Annotated[int, typer.Option(min=1, help="Interleaved env/physics blocks.")] = 5,
        physics_dt_s: Annotated[float | None, typer.Option(help="Physics timestep (default: the env's).")] = None,
        envs: Annotated[int, typer.Option(min=1, max=64, help="With N > 1: N envs in subprocesses, in lockstep "
                                                              "threads and in run-ahead threads against one env "
                                                              "(collection speed-up, all cores).")] = 1,
        lag: Annotated[int | None, typer.Option(min=1, max=10_000, help="With --envs: steps a run-ahead env may "
                                                                        "be ahead of the merged order (default 4).")]
        = None,
        all_info: Annotated[bool, typer.Option("--all-info", help="With --envs: the workers send every info entry "
                                                                  "back, not only what training reads.")] = False,
        as_json: Annotated[bool, typer.Option("--json", help="Print a JSON line last.")] = False,
        robot: RobotOpt = None,
        robot_map: MapOpt = None,
    ) -> None:
        """Env control steps/s on one core against physics alone; efficiency = env / physics."""
        from flipper_rl.bench.env import bench_env, bench_vector_env
        from flipper_rl.training.collect import VECTOR_ENVS

        robot_kwargs(robot, None, None, None, robot_map)  # a bad --robot or --map is one clear line

        if envs == 1 and (all_info or lag is not None):
            fail(f"{'--all-info' if all_info else '--lag'} applies to --envs N with N > 1")
        if envs > 1:
            if physics_dt_s is not None:
                fail("--physics-dt-s applies to the one-env benchmark, not to --envs")
            kwargs = {"info_keys": None} if all_info else {}
            if lag is not None:
                kwargs["lag"] = lag
            result = bench_vector_env(num_envs=envs, steps=min(steps, 300), repeats=min(repeats, 3), robot=robot,
                                      robot_map=robot_map, **kwargs)
            typer.echo(f"one env {result['single_env_steps_per_s']:.0f} steps/s; {envs} envs: " + ", ".join(
                f"{kind} {result[kind]['steps_per_s']:.0f} steps/s (speed-up {result[kind]['speedup']:.2f})"
                for kind in VECTOR_ENVS) + f" (run-ahead lag {result['lag']}) on {result['cores']} cores")
            if as_json:
                typer.echo(json.dumps(result))
            return
        result = bench_env(steps=steps, repeats=repeats, physics_dt_s=physics_dt_s, robot=robot, robot_map=robot_map)
        typer.echo(f"env {result['env_steps_per_s']:.0f} steps/s, physics only {result['physics_steps_per_s']:.0f} "
                   f"steps/s, efficiency {result['efficiency']:.2f} (dt {result['physics_dt_s']} s)")
        if as_json:
            typer.echo(json.dumps(result))
