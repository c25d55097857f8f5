"""Command-line hooks: ``export`` (a policy as ONNX + contract) and ``bench deploy`` (on-robot latency).

Mount them with :func:`register`. Each command imports what it runs when it runs.
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from flipper_rl.cli.common import fail


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add ``export`` to ``app`` and ``deploy`` to ``bench_app``."""

    @app.command("export")
    def export_cmd(
        policy: Annotated[str, typer.Option(help="A shipped controller (pretrained, pretrained-multi, ...), a run "
                                                 "directory or a checkpoint file.")] = "pretrained",
        out: Annotated[str, typer.Option(help="Output folder: policy.onnx, contract.json, model_card.json; a new "
                                              "or empty folder, or an export with --force.")
                       ] = "exported/pretrained",
        force: Annotated[bool, typer.Option("--force", help="Replace the export already at --out (atomically).")
                         ] = False,
        as_json: Annotated[bool, typer.Option("--json", help="Print the contract as the last line.")] = False,
    ) -> None:
        """Export a policy for a robot: an ONNX graph, its contract (inputs, units, timing) and model card,
        written as one unit (a temporary folder beside --out renamed into place)."""
        from flipper_rl.export import OutError, export_policy_dir
        from flipper_rl.storage import CheckpointError, RunDirError, StorageError

        try:
            contract = export_policy_dir(policy, out, force=force)
        except (StorageError, RunDirError, OutError) as exc:
            fail(f"--out {out!r}: {exc}")
        except (FileNotFoundError, CheckpointError, ValueError, RuntimeError) as exc:
            fail(f"--policy {policy!r}: {exc}")
        check = contract["export_check"]
        typer.echo(f"{out}/policy.onnx ({contract['kind']} policy, {policy}), {out}/contract.json; ONNX Runtime vs "
                   f"torch on {check['observations']} random observations: max abs diff {check['max_abs_diff']:.2g}")
        if as_json:
            typer.echo(json.dumps(contract, default=str))

    @bench_app.command("deploy")
    def bench_deploy_cmd(
        policies: Annotated[str | None, typer.Option(help="Comma-separated shipped controllers (default: all).")
                            ] = None,
        steps: Annotated[int, typer.Option(min=100, help="Timed control steps per policy.")] = 10_000,
        as_json: Annotated[bool, typer.Option("--json", help="Print the results as JSON (last line).")] = False,
    ) -> None:
        """Latency of one deployed control step (preprocessing + ONNX inference), p50 / p99 / p99.9, and the
        torch policy's call beside it."""
        from flipper_rl.bench.deploy import bench_deploy

        try:
            result = bench_deploy(policies.split(",") if policies else None, steps)
        except (FileNotFoundError, ValueError) as exc:
            fail(str(exc))
        for row in result["rows"]:
            r, t = row["runtime"], row["torch_policy_call"]
            typer.echo(f"{row['policy']:<22} runtime p50 {r['p50_ms']:.3f} p99 {r['p99_ms']:.3f} p99.9 "
                       f"{r['p999_ms']:.3f} ms | torch p50 {t['p50_ms']:.3f} p99 {t['p99_ms']:.3f} p99.9 "
                       f"{t['p999_ms']:.3f} ms")
        if as_json:
            typer.echo(json.dumps(result))
