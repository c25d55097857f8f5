"""A URDF and its map file given straight to the env and the commands (``robot="x.urdf", robot_map=...``,
``--robot x.urdf --map x.map.toml``): the same robot, model and episode as the robot file ``robots import``
writes from them, each wrong pairing refused in one line naming the value, and a run trained on it that
records both files, resumes and evaluates on the same robot."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flipper_rl.cli.app import app
from flipper_rl.envs.flipper import FlipperStairsEnv
from flipper_rl.envs.spec import FlipperEnvSpec
from flipper_rl.sim.robot_description import load_robot
from flipper_rl.sim.robot_import import import_robot, imported_toml

DATA = Path(__file__).parent / "data" / "fixture_tracker"
URDF, XACRO, MAP = (str(DATA / name) for name in ("fixture_tracker.urdf", "fixture_tracker.urdf.xacro",
                                                  "fixture_tracker.map.toml"))
runner = CliRunner()


@pytest.fixture(scope="module")
def robot_file(tmp_path_factory) -> str:
    """The robot file ``flipper-rl robots import`` writes from the fixture."""
    path = tmp_path_factory.mktemp("imported") / "fixture.toml"
    path.write_text(imported_toml(import_robot(Path(URDF), Path(MAP))), encoding="utf-8")
    return str(path)


def _episode(env: FlipperStairsEnv, steps: int = 6) -> list[dict]:
    """The reset observation and those after ``steps`` fixed actions (flippers swung up, then down)."""
    obs, _ = env.reset(seed=7)
    out = [obs]
    for i in range(steps):
        obs, *_ = env.step(np.full(env.action_space.shape, 0.8 if i < 3 else -0.5, dtype=np.float32))
        out.append(obs)
    return out


@pytest.mark.parametrize("source", [URDF, XACRO])
def test_the_env_from_the_urdf_is_the_env_from_its_robot_file(robot_file, source):
    direct = FlipperStairsEnv(robot=source, robot_map=MAP)
    from_file = FlipperStairsEnv(robot=robot_file)
    assert direct.robot_description == from_file.robot_description
    first, second = _episode(direct), _episode(from_file)
    # the compiled models: every body's mass, and the state after the reset's settle
    assert np.array_equal(direct.model.body_mass, from_file.model.body_mass)
    assert direct.model.nq == from_file.model.nq and direct.model.nbody == from_file.model.nbody
    assert np.array_equal(direct.data.qpos, from_file.data.qpos)
    for a, b in zip(first, second, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert direct.robot_description.name == "fixture-tracker"  # the URDF's robot, not the default chair


def test_an_env_built_again_does_not_import_again():
    assert load_robot(URDF, MAP) is load_robot(URDF, MAP)
    assert FlipperStairsEnv(robot=URDF, robot_map=MAP).robot_description is load_robot(URDF, MAP)


def test_an_edited_map_imports_anew(tmp_path):
    text = Path(MAP).read_text().replace('fixture_tracker = "."', f'fixture_tracker = "{DATA}"')
    robot_map = tmp_path / "map.toml"
    robot_map.write_text(text)
    before = load_robot(URDF, robot_map)
    robot_map.write_text(text.replace('name = "fixture-tracker"', 'name = "fixture-renamed"'))
    assert load_robot(URDF, robot_map).name == "fixture-renamed" and before.name == "fixture-tracker"


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"robot_map": MAP}, r"robot_map='.*fixture_tracker\.map\.toml' given without a URDF robot \(robot='b-free'\)"),
    ({"robot": "tracked-chair", "robot_map": MAP}, r"given without a URDF robot \(robot='tracked-chair'\)"),
    ({"robot": URDF}, r"robot='.*fixture_tracker\.urdf' needs robot_map=MAP\.toml"),
    ({"robot": XACRO}, r"robot='.*fixture_tracker\.urdf\.xacro' needs robot_map"),
    ({"robot": URDF, "robot_map": "no/such/map.toml"}, r"robot_map='no/such/map\.toml': no such file"),
    ({"robot": "no/such/robot.urdf", "robot_map": MAP}, r"robot='no/such/robot\.urdf': no such file"),
    ({"robot": URDF, "robot_map": 3}, r"robot_map=3; allowed: the path of a map file"),
])
def test_a_wrong_pairing_is_refused_naming_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message) as info:
        FlipperStairsEnv(**kwargs)
    assert "\n" not in str(info.value)


def test_a_bad_map_is_refused_naming_the_file_and_the_key(tmp_path):
    robot_map = tmp_path / "bad.map.toml"
    robot_map.write_text("colour = 'red'\n" + Path(MAP).read_text())
    with pytest.raises(ValueError, match=r"map file '.*bad\.map\.toml': unknown key\(s\) 'colour'"):
        FlipperStairsEnv(robot=URDF, robot_map=str(robot_map))


def test_the_keyword_is_left_out_of_stored_keywords_unless_given():
    assert "robot_map" not in FlipperEnvSpec.from_keywords(robot="tracked-chair").to_keywords()
    spec = FlipperEnvSpec.from_keywords(robot=URDF, robot_map=MAP)
    assert spec.to_keywords() == {"robot": URDF, "robot_map": MAP}
    back = FlipperEnvSpec.from_json(json.loads(json.dumps(spec.to_json())))
    assert back == spec and back.chair.description == load_robot(URDF, MAP)


def test_an_evaluation_robot_of_its_own_replaces_the_urdf_and_its_map():
    from flipper_rl.training.config import EnvConfig
    from flipper_rl.training.envs import make_env

    kwargs = {"robot": URDF, "robot_map": MAP}
    assert make_env(EnvConfig(env_kwargs=kwargs), evaluation=True).unwrapped.robot_description.name == "fixture-tracker"
    other = EnvConfig(env_kwargs=kwargs, eval_env_kwargs={"robot": "tracked-chair"})
    assert make_env(other, evaluation=True).unwrapped.robot_description.name == "tracked-chair"
    assert make_env(other).unwrapped.robot_description.name == "fixture-tracker"


def test_robots_show_prints_the_imported_robot_file(robot_file):
    result = runner.invoke(app, ["robots", "--show", URDF, "--map", MAP])
    assert result.exit_code == 0, result.output
    head, body = result.output.split("\n", 1)
    assert load_robot(robot_file).fingerprint() in head
    lines = Path(robot_file).read_text().splitlines(keepends=True)
    # the written file is the same TOML after the import's comments (its command, sha256 and assumptions)
    assert body == "".join(lines[next(i for i, line in enumerate(lines) if not line.startswith("#")):])
    assert 'name = "fixture-tracker"' in body


def test_eval_runs_the_urdf_and_names_both_files():
    result = runner.invoke(app, ["eval", "--robot", URDF, "--map", MAP, "--episodes", "1", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output.strip().splitlines()[-1])
    assert summary["robot"] == URDF and summary["robot_map"] == MAP and summary["episodes"] == 1


@pytest.mark.parametrize(("args", "message"), [
    (["eval", "--map", MAP], "--map '.*fixture_tracker.map.toml' applies to a URDF robot only"),
    (["eval", "--robot", "b-free", "--map", MAP], "applies to a URDF robot only; .*not --robot 'b-free'"),
    (["eval", "--robot", URDF], "--robot '.*fixture_tracker.urdf' needs --map MAP.toml"),
    (["robots", "--show", URDF], "--show '.*fixture_tracker.urdf' needs --map"),
    (["robots", "--map", MAP], "--map '.*' goes with --show"),
    (["bench", "env", "--map", MAP], "applies to a URDF robot only"),
])
def test_a_wrong_pairing_on_the_command_line_is_one_line(args, message):
    result = runner.invoke(app, [*args, "--episodes", "1"] if args[0] == "eval" else args)
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert re.search(message, lines[0]), lines[0]


def test_a_run_on_the_urdf_records_both_resumes_and_evaluates_on_it(tmp_path):
    from flipper_rl.agents.policies.load import controller_factory
    from flipper_rl.experiments.robustness import Cell, run_matrix

    run = tmp_path / "run"
    sets = ["max_episode_steps=5", "eval_episodes=0", "learning_starts=1000", "batch_size=4", "buffer_size=64",
            "hidden=8", "conv_filters=2", "vector_dim=4", "checkpoint_every=10"]
    common = [a for s in sets for a in ("--set", s)] + ["--no-progress"]
    res = runner.invoke(app, ["train", "--algo", "td3", "--total-steps", "10", "--robot", URDF, "--map", MAP,
                              "--out", str(run), *common])
    assert res.exit_code == 0, res.output
    env_kwargs = json.loads((run / "config.json").read_text())["env"]["env_kwargs"]
    assert env_kwargs["robot"] == URDF and env_kwargs["robot_map"] == MAP
    res = runner.invoke(app, ["train", "--resume", str(run), "--total-steps", "20", "--no-progress"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["steps"] == 20
    # without --robot, the run's policy asks for its own robot: the URDF with its map
    _, needs = controller_factory(str(run))
    assert needs["robot"] == URDF and needs["robot_map"] == MAP
    with pytest.raises(ValueError, match="trained on robot 'fixture-tracker'"):
        controller_factory(str(run), robot="b-free")
    for robot_args in ([], ["--robot", URDF, "--map", MAP]):  # its own robot, or that robot asked for
        res = runner.invoke(app, ["eval", "--policy", str(run), *robot_args, "--episodes", "1", "--json"])
        assert res.exit_code == 0, res.output
        summary = json.loads(res.output.strip().splitlines()[-1])
        assert summary["robot"] == URDF and summary["robot_map"] == MAP
    # a robustness cell names the robot by both keywords (as a Ray worker gets them): the policy is checked
    # against the robot they import to, and its episodes run on it
    cell = Cell("fixture", "standard", {"robot": URDF, "robot_map": MAP, "max_episode_steps": 5}, "fixture")
    run_matrix((cell,), [str(run)], episodes=1, seed=0, out_dir=tmp_path / "matrix", workers=1, chunk=1,
               progress=False)
    chunks = list((tmp_path / "matrix" / "chunks").rglob("*.json"))
    assert len(chunks) == 1 and len(json.loads(chunks[0].read_text())["results"]) == 1
