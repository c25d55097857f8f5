"""Sweeps that cannot run all their runs start none, and result files that cannot be read are skipped by name.

A spec is checked in one pass (types, names against their registries, every run's config and envs,
duplicates, emptiness) before anything is written; a run whose first try failed is tried again with
the spec as it is now; ``flipper-rl report`` passes over a damaged ``final_eval.json`` with a warning
line; a sweep's driver killed with SIGKILL leaves no Ray process behind.
"""

from __future__ import annotations

import copy
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_report import _run
from test_sweep import _kill_session, _spec, _sweep_cmd

from flipper_rl.experiments.report import report
from flipper_rl.experiments.sweep import FINAL_EVAL, run_one, run_sweep
from flipper_rl.experiments.sweep_spec import load_sweep
from flipper_rl.storage import write_json

TINY = ('env_id = "Pendulum-v1", total_steps = 300, eval_every = 300, eval_episodes = 1, learning_starts = 100, '
        'checkpoint_every = 150, hidden = [16, 16]')
"""A DDPG run of a few seconds (``set`` of a [[runs]] table)."""
TINY_SB3 = ('env_id = "Pendulum-v1", env_kwargs = {}, eval_env_kwargs = {}, total_steps = 100, eval_every = 100, '
            'eval_episodes = 1, learning_starts = 50, net_arch = [16], vector_dim = 8, buffer_size = 1000')
"""An SB3 SAC baseline of a few seconds."""
RUN = f"[[runs]]\nname = 'a'\npreset = 'fast'\nset = {{{TINY}}}\n"


def _refused(tmp_path: Path, body: str, match: str) -> str:
    """load_sweep's one-line refusal of ``body`` (nothing written)."""
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=match) as info:
        load_sweep(_spec(tmp_path, body), out)
    message = str(info.value)
    assert "\n" not in message, message
    assert not out.exists()
    return message


# --- a table of the wrong type -----------------------------------------------------------------
@pytest.mark.parametrize("body, match", [
    (f"sweep = 5\n{RUN}", r"\[sweep\]=5 is not a table"),
    ("runs = 3", r"runs=3; allowed: \[\[runs\]\] tables"),
    ("runs = [1, 2]", r"\[\[runs\]\] #1=1 is not a table"),
    ("runs = ['a']", r"\[\[runs\]\] #1='a' is not a table"),
    (f"[[sweep]]\nseeds = [0]\n{RUN}", r"\[sweep\]=\[\{'seeds': \[0\]\}\] is not a table"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\nset = 5", r"'a': set=5 is not a table"),
    ("[[runs]]\nname = 'a'\npreset = ['fast']", r"'a': preset=\['fast'\] is not a name"),
    (f"[sweep]\nseeds = 0\n{RUN}", r"seeds=0; allowed: a non-empty list"),
    (f"[sweep]\nseeds = [true]\n{RUN}", r"seeds: True is not a whole number"),
    (f"[sweep]\nthreads_per_run = true\n{RUN}", r"threads_per_run=True"),
])
def test_a_table_of_the_wrong_type_is_refused_in_one_line(tmp_path, body, match):
    _refused(tmp_path, body, match)


# --- two runs in one directory ----------------------------------------------------------------
@pytest.mark.parametrize("body, match", [
    (f"[sweep]\nseeds = [0, 0]\n{RUN}", r"seeds=\[0, 0\]: 0 is there twice"),
    ("[sweep]\nterrains = ['train', 'heldout', 'train']\n[[runs]]\nname = 'a'\npreset = 'fast'",
     r"terrains=.*'train' is there twice"),
    (f"[sweep]\neval_terrains = ['standard', 'standard']\n{RUN}", r"eval_terrains=.*'standard' is there twice"),
    ("[[runs]]\nname = 'A'\npreset = 'fast'\n[[runs]]\nname = 'a'\npreset = 'fast'",
     r"#2: name='a' is the name of \[\[runs\]\] #1"),
])
def test_a_repeated_seed_terrain_or_name_is_refused_before_two_runs_share_a_directory(tmp_path, body, match):
    _refused(tmp_path, body, match)


# --- names against their registries, before any run ------------------------------------------
@pytest.mark.parametrize("body, match", [
    (f"[sweep]\neval_terrains = ['standard', 'bogus']\n{RUN}", r"eval_terrains: 'bogus' is not a terrain name"),
    (f"[sweep]\neval_terrains = 'standard'\n{RUN}", r"eval_terrains='standard'; allowed: a non-empty list"),
    (f"[sweep]\nterrains = []\n{RUN}", r"terrains=\[\]; allowed: a non-empty list"),
    ("[sweep]\nterrains = ['stairs']\n[[runs]]\nname = 'a'\npreset = 'fast'", r"'stairs' is not a terrain name"),
    (f"[sweep]\nterrains = ['train']\n{RUN}", r"'a' \(seed 0, terrain train\).*Pendulum-v1.*no terrain"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\nset = {env_id = 'Nope-v0'}", r"'a'.*'Nope-v0' is not a registered"),
    ("[[runs]]\nname = 'a'\nsb3 = 'SAC'\nset = {env_id = 'Nope-v0'}", r"'a'.*'Nope-v0' is not a registered"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\nset = {env_id = 'Pendulum-v1', env_kwargs = {bogus = 1}}",
     r"'a'.*env or agent cannot be made.*bogus"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\nset = {eval_env_kwargs = {terrain = 'bogus'}}",
     r"'a'.*env or agent cannot be made.*terrain='bogus'"),
    ("[[runs]]\nname = 'a'\nsb3 = 'PPO'\nset = {env_kwargs = {terrain = 'nowhere'}}", r"'a'.*terrain='nowhere'"),
    ("[[runs]]\nname = 'a'\nsb3 = 'PPO'\npreset = 'fast'", r"'a': sb3='PPO' with preset"),
    ("[[runs]]\nname = 'a'\npreset = 'fast'\nset = {seed = 3}", r"'a': set seed=3.*\[sweep\] seeds"),
    ("[[runs]]\nname = 'a'\nalgo = 'ddpg'\nset = {total_steps = 'none'}", r"total_steps"),
    ("[[runs]]\nname = 'a'\nalgo = 'dqn'", r"'a'.*agent cannot be made.*Discrete"),
    ("[[runs]]\nname = 'a'\npreset = 'climb'\nset = {env_id = 'Pendulum-v1', env_kwargs = {}, eval_env_kwargs = {}}",
     r"'a'.*agent cannot be made.*dagger needs"),
])
def test_names_and_settings_are_checked_against_their_registries_before_any_run(tmp_path, body, match):
    _refused(tmp_path, body, match)


def test_the_command_refuses_an_empty_grid_instead_of_doing_nothing(tmp_path):
    out = tmp_path / "sweep"
    done = subprocess.run(_sweep_cmd(_spec(tmp_path, f"[sweep]\nterrains = []\n{RUN}"), out), capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2, (done.returncode, done.stdout, done.stderr)
    assert "terrains=[]" in done.stderr and not out.exists()


def test_a_local_sweep_with_a_run_that_needs_more_cpus_than_the_machine_starts_nothing(tmp_path, monkeypatch):
    """Ray would queue that run for ever (no node has its CPUs): refused before Ray starts."""
    def init(**_):
        raise RuntimeError("Ray was started")

    monkeypatch.setitem(sys.modules, "ray", types.SimpleNamespace(init=init))
    cpus = (os.cpu_count() or 1) + 1
    sweep = load_sweep(_spec(tmp_path, f"[[runs]]\nname = 'a'\npreset = 'fast'\ncpus = {cpus}\nset = {{{TINY}}}\n"),
                       tmp_path / "out")
    with pytest.raises(ValueError, match=r"a_s0 reserve more CPUs than this machine's"):
        run_sweep(sweep, progress=False)
    assert not (tmp_path / "out").exists()


# --- a run that failed is tried again with the spec as it is now ------------------------------
def test_a_run_whose_first_try_failed_is_tried_again_with_the_corrected_spec(tmp_path):
    """Its first try saved the config it failed with (here: env arguments Pendulum does not take);
    the next try of the corrected spec trains the spec's config, not that one."""
    from flipper_rl.training.config import make_config

    out = tmp_path / "out"
    spec = _spec(tmp_path, f"[sweep]\neval_episodes = 0\n{RUN}")
    bad = make_config("fast", overrides={"env_id": "Pendulum-v1", "env_kwargs": {"bogus": 1}, "total_steps": 300,
                                         "seed": 0, "torch_threads": 1})
    (out / "a_s0").mkdir(parents=True)
    write_json(out / "a_s0" / "config.json", bad.to_json())  # what the failed try left (train wrote it first)
    (run,) = load_sweep(spec, out).runs
    assert run_one(run)["status"] == "done"
    assert json.loads((out / "a_s0" / "config.json").read_text())["env"]["env_kwargs"] == {}
    # the run now has a checkpoint: a spec that changes what it is may no longer be resumed into it
    (out / "a_s0" / FINAL_EVAL).unlink()
    spec.write_text(spec.read_text().replace("hidden = [16, 16]", "hidden = [32, 32]"))
    _refused_in(spec, out, r"'a' \(seed 0\): cannot resume.*hidden")


def _refused_in(spec: Path, out: Path, match: str) -> None:
    with pytest.raises(ValueError, match=match) as info:
        load_sweep(spec, out)
    assert "\n" not in str(info.value)


def test_an_sb3_run_whose_first_try_failed_is_tried_again_with_the_corrected_spec(tmp_path):
    out = tmp_path / "out"
    spec = _spec(tmp_path, f"[sweep]\neval_episodes = 0\n[[runs]]\nname = 'sac'\nsb3 = 'SAC'\nset = {{{TINY_SB3}}}\n")
    saved = {"kind": "sb3", "algo": "SAC", "env_id": "Pendulum-v1", "env_kwargs": {"bogus": 1}, "eval_env_kwargs": {},
             "total_steps": 100, "seed": 0, "eval_every": 100, "eval_episodes": 1, "learning_starts": 50,
             "net_arch": [16], "vector_dim": 8, "buffer_size": 1000, "torch_threads": 1}
    (out / "sac_s0").mkdir(parents=True)
    write_json(out / "sac_s0" / "sb3_config.json", saved)  # what train_sb3 wrote before gym.make refused it
    (run,) = load_sweep(spec, out).runs
    assert run_one(run)["status"] == "done"
    assert json.loads((out / "sac_s0" / "sb3_config.json").read_text())["env_kwargs"] == {}
    # with a model saved, the spec may extend the run but not change what it is
    (out / "sac_s0" / FINAL_EVAL).unlink()
    spec.write_text(spec.read_text().replace("total_steps = 100", "total_steps = 200"))
    load_sweep(spec, out)
    spec.write_text(spec.read_text().replace("net_arch = [16]", "net_arch = [32]"))
    _refused_in(spec, out, r"'sac' \(seed 0\): .*sac_s0 holds a model of another config \(net_arch differ")


# --- result files that cannot be read ----------------------------------------------------------
@pytest.mark.parametrize("damage, reason", [
    (b'{"steps": 1000, "wall_s": 6', "not readable JSON"),
    (b"\xff\xfe\x00", "not readable JSON"),
    (b"[]", "not a JSON object"),
    (b'{"steps": 1000, "wall_s": 60.0, "eval": 5}', "eval=5"),
    (b'{"steps": 1000, "wall_s": 60.0}', "eval=None"),
    (b'{"steps": "many", "wall_s": 60.0, "eval": {}}', "steps='many'"),
    (b'{"steps": 1000, "wall_s": 60.0, "eval": {"standard": {"success_rate": "high"}}}', "success_rate"),
    (b'{"steps": 1000, "wall_s": 60.0, "eval": {"standard": [1]}}', r"eval\['standard'\]"),
])
def test_an_unreadable_final_eval_is_skipped_with_a_warning_naming_it(tmp_path, capsys, damage, reason):
    sweep = tmp_path / "sweep"
    _run(sweep, "sac_s0", [(500, 1.0)], final=1.0)
    bad = _run(sweep, "sac_s1", [(500, 0.5)], final=0.5)
    (bad / FINAL_EVAL).write_bytes(damage)
    table = report(sweep)
    assert "| sac | 1 / 2 | 1.00 |" in table  # the readable run is tabulated, the damaged one not done
    warnings = capsys.readouterr().err.splitlines()
    assert len(warnings) == 1 and warnings[0].startswith(f"warning: {bad / FINAL_EVAL}: "), warnings
    assert re.search(reason, warnings[0]), warnings[0]


def test_a_damaged_final_eval_is_not_taken_for_a_done_run(tmp_path):
    spec = _spec(tmp_path, RUN)
    (run,) = load_sweep(spec, tmp_path / "out").runs
    run.out.mkdir(parents=True)
    (run.out / FINAL_EVAL).write_text('{"steps": 3')
    assert not run.done  # evaluated again, not skipped for ever


# --- the whole spec, generated ----------------------------------------------------------------
def _toml(value) -> str:
    """``value`` as a TOML value (inline tables and arrays)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"


TERRAIN_NAMES = st.sampled_from(["standard", "train", "heldout", "mixed", "curb-up", "multi-train"])
GOOD_SWEEPS = st.fixed_dictionaries({}, optional={
    "seeds": st.lists(st.integers(0, 3), min_size=1, max_size=3, unique=True),
    "terrains": st.lists(TERRAIN_NAMES, min_size=1, max_size=2, unique=True),
    "eval_terrains": st.lists(TERRAIN_NAMES, min_size=1, max_size=2, unique=True),
    "cpus_per_run": st.sampled_from([1, 0.5]), "threads_per_run": st.sampled_from([1, 2]),
    "eval_episodes": st.sampled_from([0, 1, 5]),
})
ENV_IDS = st.sampled_from(["flipper_rl/FlipperStairs-v0", "flipper_rl/FlipperTerrain-v0", "Pendulum-v1"])
ENV_KWARGS = st.sampled_from([{}, {"terrain": "heldout"}, {"proprioception": True}])
OWN_SETS = st.fixed_dictionaries({}, optional={  # fields every algorithm of the package has
    "total_steps": st.just(100), "env_id": ENV_IDS, "env_kwargs": ENV_KWARGS,
    "eval_env_kwargs": st.sampled_from([{}, {"terrain": "standard"}]), "eval_episodes": st.sampled_from([0, 2])})
SB3_SETS = st.fixed_dictionaries({}, optional={
    "total_steps": st.just(100), "env_id": ENV_IDS, "env_kwargs": ENV_KWARGS, "net_arch": st.just([16])})
KINDS = st.one_of(
    st.fixed_dictionaries({}, optional={"preset": st.sampled_from(["fast", "scratch", "climb", "climb-multi"]),
                                        "set": OWN_SETS}),
    st.fixed_dictionaries({"algo": st.sampled_from(["td3", "sac", "ddpg", "dqn", "dagger"])},
                          optional={"set": OWN_SETS}),
    st.fixed_dictionaries({"sb3": st.sampled_from(["PPO", "SAC", "TD3"])}, optional={"set": SB3_SETS}))
GOOD_RUNS = st.tuples(st.sampled_from(["a", "b", "ddpg-fast", "x_y", "B2"]), KINDS,
                      st.one_of(st.just({}), st.fixed_dictionaries({"cpus": st.sampled_from([1, 2])})))
GOOD_SPECS = st.fixed_dictionaries(
    {"runs": st.lists(GOOD_RUNS.map(lambda r: {"name": r[0], **r[1], **r[2]}), min_size=1, max_size=3,
                      unique_by=lambda r: r["name"].casefold())},
    optional={"sweep": GOOD_SWEEPS})
"""Specs that mostly load (some do not: a terrain for Pendulum, ...)."""
SCALARS = st.one_of(st.integers(-2, 3), st.sampled_from(["standard", "fast", "", "x", "bogus", "Nope-v0"]),
                    st.booleans(), st.sampled_from([1.5, float("nan")]))
BAD = st.one_of(SCALARS, st.lists(SCALARS, max_size=3), st.sampled_from([{}, {"a": 1}, {"terrain": "bogus"}, []]),
                st.lists(st.sampled_from(["standard", "standard", "bogus"]), max_size=3),
                st.sampled_from(["", "-a", "a b", "é", "a" * 70, "a/b", "A"]))
WHERE = st.sampled_from([
    "sweep", "runs", "other", "dup", "case",
    *(f"sweep.{k}" for k in ("seeds", "terrains", "eval_terrains", "cpus_per_run", "threads_per_run",
                             "eval_episodes", "bogus")),
    *(f"run.{k}" for k in ("name", "preset", "algo", "sb3", "set", "cpus", "extra")),
    *(f"set.{k}" for k in ("total_steps", "env_id", "env_kwargs", "eval_env_kwargs", "seed", "torch_threads",
                           "hidden", "net_arch", "curriculum", "bogus")),
])


def _mutated(spec: dict, mutations: list[tuple[str, object]]) -> dict:
    """``spec`` with each (where, value) of ``mutations`` put in (where it can go)."""
    spec = json.loads(json.dumps(spec))
    for where, value in mutations:
        # a copy: sampled_from hands out the same {} twice, and putting one object in two places made
        # a spec that contains itself (its TOML writer then recursed for ever)
        value = copy.deepcopy(value)
        runs = spec.get("runs")
        first = runs[0] if isinstance(runs, list) and runs and isinstance(runs[0], dict) else None
        part, _, key = where.partition(".")
        if part in ("sweep", "runs", "other") and not key:
            spec[part] = value
        elif part == "sweep" and isinstance(spec.setdefault("sweep", {}), dict):
            spec["sweep"][key] = value
        elif part == "run" and first is not None:
            first[key] = value
        elif part == "set" and first is not None and isinstance(first.setdefault("set", {}), dict):
            first["set"][key] = value
        elif part in ("dup", "case") and first is not None:
            name = first.get("name")
            runs.append({**first, "name": name.upper() if part == "case" and isinstance(name, str) else name})
    return spec


SPECS = st.tuples(GOOD_SPECS, st.lists(st.tuples(WHERE, BAD), max_size=2)).map(lambda s: _mutated(*s))


def _check_valid(sweep, out: Path) -> None:
    """What every run of a sweep that loads must be (an oracle that does not use the validation pass)."""
    import gymnasium as gym

    from flipper_rl.sim.terrain.catalogue import TERRAINS
    from flipper_rl.training.envs import make_env

    assert sweep.runs
    names = [r.out.name.casefold() for r in sweep.runs]
    assert len(set(names)) == len(names)
    made = set()
    for run in sweep.runs:
        assert run.out.parent == out and not isinstance(run.seed, bool) and run.seed >= 0
        assert run.terrain is None or run.terrain in TERRAINS
        assert set(run.eval_terrains) <= set(TERRAINS) and len(set(run.eval_terrains)) == len(run.eval_terrains)
        cfg = run.config()
        env_id = cfg.env_id if run.sb3 else cfg.env.env_id
        assert env_id in gym.registry
        flipper = env_id.startswith("flipper_rl/")
        assert run.terrain is None or flipper
        assert not (run.eval_episodes and flipper) or run.eval_terrains
        key = repr(cfg)
        if key not in made:  # the training env is made as the run will make it
            made.add(key)
            (make_env(cfg.env) if run.sb3 is None else gym.make(env_id, **cfg.env_kwargs)).close()


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(SPECS)
def test_a_generated_spec_is_refused_in_one_line_or_loads_into_runs_that_are_all_valid(spec):
    with tempfile.TemporaryDirectory() as tmp:
        path, out = Path(tmp) / "spec.toml", Path(tmp) / "out"
        path.write_text("".join(f"{key} = {_toml(value)}\n" for key, value in spec.items()))
        try:
            sweep = load_sweep(path, out)
        except ValueError as exc:
            assert "\n" not in str(exc) and str(exc), repr(str(exc))
        else:
            _check_valid(sweep, out)
        assert not out.exists()


# --- a killed driver ---------------------------------------------------------------------------
def _processes() -> dict[int, tuple[int, int, str]]:
    """pid -> (session, parent, command line) of every running process (an exited one waiting to be
    reaped, a zombie, holds nothing and is left out)."""
    ps = subprocess.run(["ps", "-ww", "-eo", "pid=,sid=,ppid=,stat=,args="], capture_output=True, text=True,
                        check=True).stdout
    table = {}
    for line in ps.splitlines():
        pid, sid, ppid, stat, *args = line.split(None, 4)
        if not stat.startswith("Z"):
            table[int(pid)] = (int(sid), int(ppid), args[0] if args else "")
    return table


def _left_after_kill(proc: subprocess.Popen, watchdogs: list[int], within_s: float = 15.0) -> list[str]:
    """The command lines still running of a killed driver's session and its watchdogs, once none is left
    or ``within_s`` has passed."""
    deadline = time.monotonic() + within_s
    while True:
        left = sorted(cmd[:60] for pid, (sid, _, cmd) in _processes().items()
                      if (sid == proc.pid or pid in watchdogs) and pid != os.getpid())
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.5)


def _end_driver(proc: subprocess.Popen, watchdogs: list[int]) -> None:
    """Whatever a failed kill test left: the driver, its session, its watchdogs."""
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    _kill_session(proc.pid)
    for pid in watchdogs:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the fate-sharing of Ray's processes is Linux's")
def test_a_sweep_driver_killed_with_sigkill_leaves_no_ray_process_behind(tmp_path):
    """Ray's DashboardAgent and RuntimeEnvAgent (children of the raylet, about 180 MB) used to outlive
    the driver by a minute or more; the watchdog ends them (and itself) within seconds."""
    spec = _spec(tmp_path, "[sweep]\neval_episodes = 0\n[[runs]]\nname = 'long'\npreset = 'fast'\n"
                           "set = {env_id = 'Pendulum-v1', total_steps = 1000000, hidden = [16, 16]}\n")
    out = tmp_path / "sweep"
    env = {**os.environ, "RAY_AUTH_MODE": "disabled", "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(_sweep_cmd(spec, out), env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    watchdogs: list[int] = []
    try:
        deadline = time.monotonic() + 300
        while not (out / "long_s0" / "config.json").is_file():  # Ray is up and its worker is training
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline, "the run did not start within 300 s"
            time.sleep(0.2)
        table = _processes()
        ray_processes = [cmd[:60] for sid, _, cmd in table.values() if sid == proc.pid]
        assert "ray::DashboardAgent" in ray_processes and "ray::RuntimeEnvAgent" in ray_processes, ray_processes
        watchdogs = [pid for pid, (sid, ppid, _) in table.items() if ppid == proc.pid and sid != proc.pid]
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        left = _left_after_kill(proc, watchdogs)
        assert not left, f"still running 15 s after the driver was killed: {left}"
    finally:
        _end_driver(proc, watchdogs)
