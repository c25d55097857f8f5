"""The robustness matrix (``flipper-rl robustness``): outputs, paired seeds through the one episode
loop, resumption, refusals and the Wilson intervals."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import gymnasium as gym
import pytest
import typer
from typer.testing import CliRunner

from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.cli.robustness import register
from flipper_rl.control.evaluation import evaluate
from flipper_rl.experiments import robustness
from flipper_rl.experiments.robustness import MATRICES, Cell, resolve_matrix, run_matrix
from flipper_rl.experiments.robustness_report import aggregate, wilson_interval

CELLS = (Cell("std", "standard", {"belt_speed_mps": 0.25, "max_episode_steps": 60}, "standard, 0.25 m/s"),
         Cell("down", "stairs-down", {"belt_speed_mps": 0.2}, "stairs down, 0.2 m/s"))
CONTROLLERS = ("flat", "scripted")
ARGS = {"episodes": 3, "seed": 5, "chunk": 2}
"""Chunks of 2 and 1 episodes: a pair's seeds span two chunk files."""


def _chunk_rows(out: Path, controller: str, cell: str) -> list[dict]:
    files = sorted((out / "chunks" / controller / cell).glob("*.json"), key=lambda p: int(p.stem))
    return [row for f in files for row in json.loads(f.read_text())["results"]]


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("matrix")
    return out, run_matrix(CELLS, CONTROLLERS, out_dir=out, workers=1, progress=False, **ARGS)


def test_outputs_exist_and_agree(base):
    out, report = base
    assert json.loads((out / "matrix.json").read_text()) == report
    assert [(r["controller"], r["cell"]) for r in report["results"]] == [
        (c, cell.name) for c in CONTROLLERS for cell in CELLS]
    table = (out / "matrix.md").read_text().splitlines()
    header = next(line for line in table if line.startswith("| cell |"))
    assert [h.strip() for h in header.strip("|").split("|")][1:] == list(CONTROLLERS)
    for r in report["results"]:
        rows = _chunk_rows(out, r["controller"], r["cell"])
        assert r["episodes"] == len(rows) == 3
        margins = [m for m in (row.get("min_stability_margin_deg") for row in rows) if m is not None]
        assert r["min_stability_margin_deg"] == (min(margins) if margins else None)  # None until EpisodeResult has it
        row = next(line for line in table if line.startswith(f"| {r['label']} |"))
        entry = row.strip("|").split("|")[1 + CONTROLLERS.index(r["controller"])].strip()
        lo, hi = r["success_ci95"]
        assert entry.startswith(f"{r['success_rate']:.2f} [{lo:.2f}, {hi:.2f}] · {r['flips']} flip")
        margin, held = r["min_stability_margin_deg"], r["min_sustained_margin_deg"]
        ride = r["mean_comfort_av_mps2"]
        assert ride is not None and ride > 0  # the flipper env measures the seat in every episode
        held_text = "" if held is None else f" / {held:.0f}"
        margin_text = "n/a" if margin is None else f"{margin:.0f}" + held_text
        assert entry.endswith(margin_text + f" deg · a_v {ride:.2f} m/s^2")
        assert r["successes"] == round(r["success_rate"] * 3)
    png = (out / "matrix.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 2000


def test_results_equal_evaluate_on_the_same_seeds(base):
    # Seed 7 opens a fresh env in its chunk but is the third episode of evaluate's one env: equal only
    # if nothing leaks from episode to episode (a preset terrain at a non-nominal belt speed once did).
    out, report = base
    by = {(r["controller"], r["cell"]): r for r in report["results"]}
    for controller in CONTROLLERS:
        for cell in CELLS:
            factory, needs = controller_factory(controller, cell.env_id)
            summary, results = evaluate(factory, 3, seed=5, env_kwargs={"terrain": cell.terrain, **needs,
                                                                        **cell.env_kwargs},
                                        progress=False, env_id=cell.env_id)
            expected = json.loads(json.dumps([dataclasses.asdict(r) for r in results]))
            assert _chunk_rows(out, controller, cell.name) == expected
            assert [r["seed"] for r in expected] == [5, 6, 7]
            assert {k: by[controller, cell.name][k] for k in summary} == summary


def test_rerun_recomputes_only_the_missing_chunk(base, tmp_path, monkeypatch):
    src, report = base
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    missing = out / "chunks" / "scripted" / "down" / "7.json"
    missing.unlink()
    others = {p: p.stat().st_mtime_ns for p in (out / "chunks").rglob("*.json")}
    ran = []
    real = robustness._run_chunk
    monkeypatch.setattr(robustness, "_run_chunk", lambda chunk: ran.append(chunk.path) or real(chunk))
    again = run_matrix(CELLS, CONTROLLERS, out_dir=out, workers=1, progress=False, **ARGS)
    assert ran == [missing] and missing.is_file()
    assert {p: p.stat().st_mtime_ns for p in others} == others
    assert again == report == json.loads((out / "matrix.json").read_text())
    ran.clear()
    run_matrix(CELLS, CONTROLLERS, out_dir=out, workers=1, progress=False, **ARGS)
    assert ran == []  # all done: nothing runs


@pytest.mark.parametrize(("change", "differs"), [
    ({"episodes": 4}, "episodes"), ({"seed": 6}, "seed"), ({"chunk": 3}, "chunk"),
    ({"controllers": ("scripted",)}, "controllers"),
    ({"matrix": (CELLS[0], dataclasses.replace(CELLS[1], env_kwargs={"belt_speed_mps": 0.15}))}, "matrix"),
])
def test_other_arguments_in_the_same_out_dir_are_refused(base, change, differs):
    out, _ = base
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    args = {"matrix": CELLS, "controllers": CONTROLLERS, **ARGS, **change}
    with pytest.raises(ValueError, match=rf"other arguments \({differs} differ\)"):
        run_matrix(out_dir=out, workers=1, progress=False, **args)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


def test_chunks_without_a_spec_are_refused(base, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(base[0], out)
    (out / "spec.json").unlink()
    with pytest.raises(ValueError, match="chunks but no spec.json"):
        run_matrix(CELLS, CONTROLLERS, out_dir=out, workers=1, progress=False, **ARGS)


def test_two_workers_give_the_same_matrix(base, tmp_path):
    report = run_matrix(CELLS, CONTROLLERS, out_dir=tmp_path, workers=2, progress=False, **ARGS)
    assert report == base[1]
    for controller in CONTROLLERS:
        for cell in CELLS:
            assert _chunk_rows(tmp_path, controller, cell.name) == _chunk_rows(base[0], controller, cell.name)


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(0, 200)
    assert lo == 0.0 and hi == pytest.approx(0.018845, abs=1e-5)
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(0.722460, abs=1e-5) and hi == 1.0
    assert wilson_interval(5, 10) == pytest.approx((0.236593, 0.763407), abs=1e-5)
    assert wilson_interval(1, 3) == pytest.approx((0.061490, 0.792349), abs=1e-5)
    with pytest.raises(ValueError, match="0 <= successes <= n"):
        wilson_interval(3, 2)


def test_aggregate_reads_the_stability_margin_when_present():
    row = {"seed": 0, "success": True, "flipped": False, "episode_return": 1.0, "steps": 10, "time_to_goal_s": 2.0}
    assert aggregate([row])["min_stability_margin_deg"] is None
    rows = [{**row, "seed": i, "min_stability_margin_deg": float(m)} for i, m in enumerate(range(10, 30))]
    rows[3] = {**rows[3], "flipped": True, "success": False, "time_to_goal_s": None}
    agg = aggregate(rows)
    assert agg["min_stability_margin_deg"] == 10.0 and agg["p5_stability_margin_deg"] == pytest.approx(10.95)
    assert (agg["successes"], agg["flips"], agg["episodes"]) == (19, 1, 20)
    assert agg["flip_ci95"] == pytest.approx(list(wilson_interval(1, 20)))
    assert agg["mean_time_to_goal_s"] == 2.0


def test_named_matrix_belt_speed():
    name, cells = resolve_matrix("belt-speed")
    assert name == "belt-speed" and cells == MATRICES["belt-speed"]
    assert sorted({(c.terrain, c.env_kwargs["belt_speed_mps"]) for c in cells}) == [
        (t, v) for t in ("heldout", "stairs-down-heldout") for v in (0.15, 0.2, 0.25)]
    assert len({c.name for c in cells}) == 6


def test_matrix_files(tmp_path):
    cells = [{"name": c.name, "terrain": c.terrain, "env_kwargs": c.env_kwargs, "label": c.label} for c in CELLS]
    (tmp_path / "m.json").write_text(json.dumps(cells))
    assert resolve_matrix(tmp_path / "m.json") == ("m", CELLS)
    (tmp_path / "t.toml").write_text('[[cells]]\nname = "std"\nterrain = "standard"\n'
                                     'env_kwargs = { belt_speed_mps = 0.25, max_episode_steps = 60 }\n'
                                     'label = "standard, 0.25 m/s"\n')
    assert resolve_matrix(str(tmp_path / "t.toml")) == ("t", CELLS[:1])
    (tmp_path / "bad.json").write_text(json.dumps([{"name": "x", "terrain": "moon"}]))
    with pytest.raises(ValueError, match=r"bad.json, cell 1: .*terrain='moon' is not known; allowed: standard"):
        resolve_matrix(tmp_path / "bad.json")
    (tmp_path / "extra.toml").write_text('[[cells]]\nname = "x"\nterrain = "standard"\nspeed = 1\n')
    with pytest.raises(ValueError, match=r"unknown: \['speed'\]"):
        resolve_matrix(tmp_path / "extra.toml")
    with pytest.raises(ValueError, match="'no-such-matrix' is neither a named matrix .*belt-speed"):
        resolve_matrix("no-such-matrix")


@pytest.mark.parametrize(("change", "message"), [
    ({"episodes": 0}, "episodes=0 is out of range"), ({"chunk": 0}, "chunk=0 is out of range"),
    ({"workers": 0}, "workers=0 is out of range"), ({"seed": -1}, "seed=-1 is out of range"),
    ({"controllers": ["flat", "no-such-controller"]}, "controller 'no-such-controller': .*allowed: scripted, flat"),
    ({"controllers": ["flat", "flat"]}, "names a controller more than once"),
    ({"controllers": ["a/b", "a_b"]}, "share a folder"),
    ({"matrix": [CELLS[0], CELLS[0]]}, "cell name.* std appear more than once"),
    ({"matrix": [Cell("x", "standard", {"bogus_kw": 1})]}, "cell 'x': the env refuses .*bogus_kw"),
    ({"matrix": [Cell("x", "standard", {"belt_speed_mps": 3.0})]}, "belt_speed_mps=3.0 is out of range"),
])
def test_bad_inputs_are_clear_errors(tmp_path, change, message):
    args = {"matrix": CELLS, "controllers": CONTROLLERS, "workers": 1, **ARGS, **change}
    with pytest.raises(ValueError, match=message):
        run_matrix(out_dir=tmp_path / "out", progress=False, **args)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kwargs", [
    {"name": "a/b", "terrain": "standard"}, {"name": "x", "terrain": "moon"},
    {"name": "x", "terrain": "standard", "env_kwargs": {"terrain": "heldout"}},
    {"name": "x", "terrain": "standard", "env_kwargs": {"f": object()}},
])
def test_bad_cells_are_refused(kwargs):
    with pytest.raises(ValueError, match="cell"):
        Cell(**kwargs)


def _app() -> typer.Typer:
    app = typer.Typer()

    @app.callback()
    def main() -> None:  # a group, so that the command keeps its name as in flipper-rl
        pass

    register(app)
    return app


def test_cli_resumes_the_matrix_and_prints_json(base, tmp_path):
    cells = [{"name": c.name, "terrain": c.terrain, "env_kwargs": c.env_kwargs, "label": c.label} for c in CELLS]
    (tmp_path / "cells.json").write_text(json.dumps(cells))
    shutil.copytree(base[0], tmp_path / "out")  # same arguments: every chunk is resumed, none runs
    result = CliRunner().invoke(_app(), [
        "robustness", "--matrix", str(tmp_path / "cells.json"), "--controllers", "flat, scripted", "--episodes", "3",
        "--seed", "5", "--chunk", "2", "--workers", "1", "--out", str(tmp_path / "out"), "--no-progress", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output.strip().splitlines()[-1]) == base[1]
    assert "| standard, 0.25 m/s |" in result.output


@pytest.mark.parametrize(("argv", "message"), [
    (["--matrix", "no-such-matrix"], "no-such-matrix"), (["--episodes", "0"], "episodes=0"),
    (["--controllers", " , "], "names no controller"), (["--controllers", "nope"], "controller 'nope'"),
    (["--robot", "no-such-robot"], "--robot"), (["--map", "m.toml"], "--map 'm.toml' applies to a URDF robot only"),
])
def test_cli_errors(tmp_path, argv, message):
    result = CliRunner().invoke(_app(), ["robustness", "--out", str(tmp_path / "o"), *argv])
    assert result.exit_code == 2 and "error:" in result.output and message in result.output, result.output


def test_cli_robot_puts_every_cell_on_that_robot(tmp_path):
    cells = [{"name": c.name, "terrain": c.terrain, "env_kwargs": {**c.env_kwargs, "max_episode_steps": 5},
              "label": c.label} for c in CELLS]
    (tmp_path / "cells.json").write_text(json.dumps(cells))
    result = CliRunner().invoke(_app(), [
        "robustness", "--matrix", str(tmp_path / "cells.json"), "--controllers", "flat", "--episodes", "1",
        "--workers", "1", "--robot", "tracked-chair", "--out", str(tmp_path / "out"), "--no-progress", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output.strip().splitlines()[-1])
    assert [c["env_kwargs"]["robot"] for c in report["spec"]["matrix"]] == ["tracked-chair"] * len(CELLS)
    assert [c["name"] for c in report["spec"]["matrix"]] == [c.name for c in CELLS]
    assert all(c["label"].endswith(", on tracked-chair") for c in report["results"])


def _speed_policy(tmp_path: Path) -> Path:
    """An untrained small actor saved as a checkpoint, trained (it says) with the speed action."""
    import gymnasium as gym
    import numpy as np
    import torch

    import flipper_rl
    from flipper_rl.agents.net_config import NetConfig
    from flipper_rl.agents.networks import build_actor
    from flipper_rl.agents.obs import ObsSpec
    from flipper_rl.agents.policies.actor import Policy
    from flipper_rl.storage import save_checkpoint

    env_kwargs = {"proprioception": True, "actions": ["flippers", "speed"]}
    env = gym.make(flipper_rl.ENV_ID, **env_kwargs)
    spec, space = ObsSpec.from_space(env.observation_space), env.action_space
    env.close()
    torch.manual_seed(0)
    cfg = NetConfig(conv_filters=(4, 8), vector_dim=16, hidden=(32, 32))
    policy = Policy(build_actor(spec, 3, cfg).eval(), spec, np.asarray(space.low), np.asarray(space.high), cfg,
                    "td3", flipper_rl.ENV_ID, env_kwargs)
    save_checkpoint(tmp_path / "speed.pt", {"kind": "policy", "policy": policy.to_payload()})
    return tmp_path / "speed.pt"


def test_a_cell_may_set_what_the_controller_needs_alike_but_not_otherwise(tmp_path):
    # A policy that needs the speed action, in a cell that also gives it: one merge of the two (the
    # chunk runner once passed both to gym.make and failed with "multiple values for keyword 'actions'").
    path = str(_speed_policy(tmp_path))
    cell = Cell("speed", "standard", {"actions": ("flippers", "speed"), "max_episode_steps": 3}, "with speed")
    report = run_matrix([cell], [path], episodes=1, seed=0, out_dir=tmp_path / "out", workers=1, progress=False)
    assert report["results"][0]["episodes"] == 1
    clash = Cell("flippers", "standard", {"actions": ["flippers"], "max_episode_steps": 3}, "flippers only")
    message = r"cell 'flippers'.*actions=\['flippers'\].*needs actions=\['flippers', 'speed'\]"
    with pytest.raises(ValueError, match=message):
        run_matrix([clash], [path], episodes=1, seed=0, out_dir=tmp_path / "out2", workers=1, progress=False)
    assert not (tmp_path / "out2").exists()


@pytest.mark.parametrize("cell", MATRICES["asymmetric"] + MATRICES["rough"], ids=lambda c: c.name)
def test_the_asymmetric_matrix_runs_its_robot_on_its_terrain(cell):
    env = gym.make(cell.env_id, terrain=cell.terrain, **cell.env_kwargs)
    env.reset(seed=0)
    assert env.unwrapped.robot_description.name == cell.env_kwargs["robot"]
    assert cell.terrain.endswith("-heldout") and cell.terrain.split("-heldout")[0] in cell.name
    env.close()
