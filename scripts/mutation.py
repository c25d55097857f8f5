"""Mutation testing of the modules whose bugs would silently corrupt results (``make mutation``).

Runs mutmut once per module, each time with only the tests that exercise that module, and prints
the score per module (killed / total). Slow (tens of minutes for all modules on two cores) and not
part of ``make test`` or CI.

Each module runs in its own snapshot of ``src/``, ``tests/`` and ``pyproject.toml`` under
``.mutation/<module>/`` (mutmut reads its configuration from the current directory, and the
per-module test selection is a configuration key): the working tree is never modified, edits made
while a run is going on do not leak into it, and each module keeps its own results to inspect
afterwards (``cd .mutation/rewards && ../../.venv/bin/mutmut show <mutant>`` or ``mutmut browse``).
The shared mutmut settings live in ``[tool.mutmut]`` of ``pyproject.toml``; this file adds the
module to mutate and its tests.

Usage:
    python scripts/mutation.py                  # every module, in the order below
    python scripts/mutation.py rewards replay   # some modules
    python scripts/mutation.py --list           # modules and their tests
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MODULES: dict[str, tuple[str, tuple[str, ...]]] = {
    # name: (source file, tests that exercise it). The one place that says which tests cover
    # which module; smallest (fastest) modules first.
    "depth_codec": ("src/flipper_rl/depth_codec.py",
                    ("tests/test_depth_codec.py", "tests/test_sensors.py", "tests/agents/test_replay.py")),
    "rewards": ("src/flipper_rl/sim/rewards.py", ("tests/test_rewards.py", "tests/test_env.py")),
    # replay: with the stream and n-step tests that call the replay directly (not their training runs)
    "replay": ("src/flipper_rl/agents/replay.py",
               ("tests/agents/test_replay.py", "tests/agents/test_targets.py",
                "tests/agents/test_replay_streams.py::test_interleaved_windows_follow_each_envs_own_episode",
                "tests/agents/test_replay_streams.py::test_two_interleaved_envs_store_each_frame_once_and_read_back_exactly",
                "tests/agents/test_replay_streams.py::test_a_checkpoint_with_episode_end_flags_loads_as_one_stream",
                "tests/agents/test_replay_streams.py::test_a_first_step_cuts_the_streams_episode_in_progress",
                "tests/agents/test_nstep.py::test_hand_computed_windows_with_termination_truncation_head_and_wrap",
                "tests/agents/test_nstep.py::test_windows_match_a_brute_force_reference_through_wrap_arounds",
                "tests/agents/test_nstep.py::test_stacked_frames_of_the_window_end_are_read_back_bit_exactly",
                "tests/agents/test_nstep.py::test_one_step_batches_are_the_old_ones",
                "tests/agents/test_nstep.py::test_single_step_episodes_give_one_step_samples_with_gamma_as_discount",
                "tests/agents/test_nstep.py::test_state_dict_round_trip_keeps_episode_ends",
                "tests/agents/test_nstep.py::test_td_target_of_a_three_step_batch")),
    "terrain": ("src/flipper_rl/sim/terrain/stairs.py",
                ("tests/test_terrain.py", "tests/test_terrain_mutants.py", "tests/test_env_rules.py")),
    "terrain_base": ("src/flipper_rl/sim/terrain/base.py",
                     ("tests/test_terrain.py", "tests/test_terrain_mutants.py", "tests/test_course.py")),
    "evaluation": ("src/flipper_rl/control/evaluation.py",
                   ("tests/test_evaluation.py", "tests/test_cli_eval.py", "tests/agents/test_run.py",
                    "tests/test_controllers.py")),
    # ddpg: the tests that call the agent directly. The training runs of test_resume.py and
    # test_run.py (seconds each) would run for every mutant of the agent; test_ddpg_mutants.py checks
    # the same parts directly (one gradient step against Algorithm 1 written out, the schedule, the
    # checkpoint round trip) in well under a second each.
    "ddpg": ("src/flipper_rl/agents/algorithms/ddpg.py",
             ("tests/test_ddpg_mutants.py", "tests/agents/test_update_direction.py", "tests/agents/test_targets.py",
              "tests/agents/test_run.py::test_ddpg_warm_up_acts_uniformly_until_learning_starts_then_follows_the_policy",
              "tests/agents/test_run.py::test_ddpg_without_random_warm_up_follows_the_policy_from_the_first_step",
              "tests/agents/test_run.py::test_ddpg_exploring_action_is_the_policy_plus_noise_clipped",
              "tests/agents/test_run.py::test_ddpg_updates_once_the_buffer_holds_a_batch_and_averages_the_step_metrics")),
    # off_policy: the base every replay-based agent runs on (warm-up, the update guard and schedule,
    # augmentation, checkpoints); the unit tests of test_off_policy.py and the DDPG tests above that
    # reach it, not the whole-run tests of test_off_policy.py (names with _run_; seconds a mutant).
    "off_policy": ("src/flipper_rl/agents/off_policy.py",
                   ("tests/test_ddpg_mutants.py", "tests/agents/test_update_direction.py",
                    "tests/agents/test_run.py::test_ddpg_warm_up_acts_uniformly_until_learning_starts_then_follows_the_policy",
                    "tests/agents/test_run.py::test_ddpg_without_random_warm_up_follows_the_policy_from_the_first_step",
                    "tests/agents/test_run.py::test_ddpg_exploring_action_is_the_policy_plus_noise_clipped",
                    "tests/agents/test_run.py::test_ddpg_updates_once_the_buffer_holds_a_batch_and_averages_the_step_metrics",
                    "tests/agents/test_off_policy.py::test_every_replay_based_algorithm_is_one_base_with_one_shared_config",
                    "tests/agents/test_off_policy.py::test_a_shared_setting_an_algorithm_cannot_use_is_refused_by_name",
                    "tests/agents/test_off_policy.py::test_naf_and_dqn_bootstrap_an_n_step_batch_with_its_per_sample_discount",
                    "tests/agents/test_off_policy.py::test_naf_asymmetric_head_reads_the_privileged_state_and_its_policy_does_not",
                    "tests/agents/test_off_policy.py::test_augmentation_shifts_every_sampled_batch_from_the_agents_saved_generator",
                    "tests/agents/test_off_policy.py::test_observe_hands_the_replay_every_field_of_the_transition",
                    "tests/agents/test_off_policy.py::test_an_episode_starts_with_the_noise_reset_and_no_reset_options",
                    "tests/agents/test_off_policy.py::test_the_shifts_come_from_the_agents_own_generator_not_torchs_global_one",
                    "tests/agents/test_nstep.py::test_agents_take_n_step_and_their_critic_loss_falls",
                    "tests/agents/test_pre_layout_runs.py::test_an_old_checkpoint_loads_into_todays_agent_and_saves_back_bit_for_bit")),
    "sensors": ("src/flipper_rl/sim/sensors.py", ("tests/test_sensors.py", "tests/test_sensors_mutants.py")),
    # imitation and dagger: the fast tests only. The three whole-run tests of test_imitation.py (a
    # DAgger run, its resume, the CLI; ~7 s each) would run for every mutant of a function they reach,
    # ~20 s a mutant; the *_mutants.py files check the same code directly (ring, checkpoint round trip,
    # rounds, labels) in well under a second each.
    "imitation": ("src/flipper_rl/agents/imitation.py",
                  ("tests/test_imitation_mutants.py",
                   "tests/test_imitation.py::test_dataset_round_trip_is_the_quantized_observation",
                   "tests/test_imitation.py::test_bc_epochs_fit_a_fixed_target")),
    "dagger": ("src/flipper_rl/agents/algorithms/dagger.py",
               ("tests/test_dagger_mutants.py",
                "tests/test_imitation.py::test_bad_dagger_config",
                "tests/test_imitation.py::test_dagger_stores_the_experts_label_not_the_executed_action",
                "tests/test_imitation.py::test_beta_mixing_follows_beta_decay_per_round")),
}

# mutmut's verdicts that count as "the tests noticed": a timeout is a mutant that made a test hang
# (e.g. a loop that no longer ends), which a test run does notice.
KILLED = {"killed", "timeout"}
# One torch/BLAS thread per process: the machine has two cores, shared with other work.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
_SNAPSHOT_IGNORE = shutil.ignore_patterns("__pycache__", "*.egg-info", ".hypothesis", ".pytest_cache")


def _toml_value(value: object) -> str:
    """TOML for the few value types the mutmut table holds (JSON spells these the same way)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return json.dumps(value)


def _module_pyproject(text: str, source: str, tests: tuple[str, ...], deselect: tuple[str, ...] = ()) -> str:
    """``pyproject.toml`` text with ``[tool.mutmut]`` narrowed to one module and its tests."""
    cfg = dict(tomllib.loads(text).get("tool", {}).get("mutmut", {}))
    cfg["only_mutate"] = [source]
    cfg["pytest_add_cli_args_test_selection"] = [*tests, *(a for node in deselect for a in ("--deselect", node))]
    # drop the original table (header up to the next table header) and append the narrowed one
    without = re.sub(r"(?ms)^\[tool\.mutmut\]\n.*?(?=^\[|\Z)", "", text)
    table = "\n".join(f"{k} = {_toml_value(v)}" for k, v in cfg.items())
    return f"{without.rstrip()}\n\n[tool.mutmut]\n{table}\n"


def _snapshot(workdir: Path, source: str, tests: tuple[str, ...], fresh: bool, deselect: tuple[str, ...] = ()) -> None:
    """Copy the working tree's sources, tests and config into ``workdir``.

    Raises:
        SystemExit: A listed test file does not exist (a renamed test would silently lower the score).
    """
    if fresh and workdir.exists():
        shutil.rmtree(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    for sub in ("src", "tests"):
        shutil.rmtree(workdir / sub, ignore_errors=True)
        shutil.copytree(ROOT / sub, workdir / sub, ignore=_SNAPSHOT_IGNORE)
    # entries are test files or pytest node ids (``file::test``); the file part must exist
    missing = [t for t in tests if not (workdir / t.split("::")[0]).exists()]
    if missing:
        raise SystemExit(f"tests listed for {source} do not exist: {missing}")
    text = (ROOT / "pyproject.toml").read_text()
    (workdir / "pyproject.toml").write_text(_module_pyproject(text, source, tests, deselect))


def _mutmut(workdir: Path, *args: str, capture: bool = False) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("mutmut")  # the console script, as mutmut asks to be run
    env = {**os.environ, **THREAD_ENV}
    env.pop("PYTHONPATH", None)  # mutmut puts its mutated copy first on sys.path; nothing may shadow it
    return subprocess.run([str(exe), *args], cwd=workdir, env=env, text=True,
                          capture_output=capture, check=False)


def _results(workdir: Path) -> dict[str, str]:
    """Mutant name -> mutmut's verdict, for every mutant of the run in ``workdir``."""
    out = _mutmut(workdir, "results", "--all=true", capture=True).stdout
    return dict(m.groups() for m in re.finditer(r"^\s*(\S+): (.+)$", out, re.M))


def run_module(name: str, workdir: Path, max_children: int, fresh: bool, deselect: tuple[str, ...] = ()) -> dict:
    """Mutation-test one module; returns its counts and writes its survivors' diffs."""
    source, tests = MODULES[name]
    wd = workdir / name
    _snapshot(wd, source, tests, fresh, tuple(d for d in deselect if d.split("::")[0] in tests))
    start = time.monotonic()
    proc = _mutmut(wd, "run", "--max-children", str(max_children))
    wall = time.monotonic() - start
    verdicts = _results(wd)
    if proc.returncode != 0 or not verdicts:
        raise SystemExit(f"mutmut failed for {name} (exit {proc.returncode}); see the output above")
    survivors = sorted(k for k, v in verdicts.items() if v not in KILLED)
    with open(wd / "survivors.txt", "w") as f:  # one diff per surviving mutant, to review
        for key in survivors:
            diff = _mutmut(wd, "show", key, capture=True).stdout
            f.write(f"{diff.rstrip()}\n\n")
    killed = sum(v in KILLED for v in verdicts.values())
    return {"module": name, "killed": killed, "total": len(verdicts),
            "score": 100.0 * killed / len(verdicts), "wall_s": round(wall),
            "not_killed": {k: verdicts[k] for k in survivors}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", metavar="MODULE",
                        help=f"modules to test (default: all): {', '.join(MODULES)}")
    parser.add_argument("--workdir", type=Path, default=ROOT / ".mutation", help="where the snapshots go")
    parser.add_argument("--max-children", type=int, default=1, help="parallel mutant workers (default 1)")
    parser.add_argument("--keep", action="store_true",
                        help="keep earlier verdicts of unchanged functions (default: test every mutant again)")
    parser.add_argument("--deselect", action="append", default=[], metavar="NODEID",
                        help="leave this test out (pytest --deselect), e.g. one that fails for reasons unrelated "
                             "to the module (mutmut needs a passing clean run); repeatable; say so with the score")
    parser.add_argument("--list", action="store_true", help="print the modules and their tests, then exit")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.modules) - set(MODULES))
    if unknown:
        parser.error(f"unknown module(s) {unknown}; choose from {', '.join(MODULES)}")
    if args.list:
        for name, (source, tests) in MODULES.items():
            print(f"{name:12s} {source}: {' '.join(tests)}")
        return 0
    rows = []
    for name in args.modules or list(MODULES):
        print(f"=== mutation testing {name} ===", flush=True)
        rows.append(run_module(name, args.workdir, args.max_children, fresh=not args.keep,
                               deselect=tuple(args.deselect)))
        r = rows[-1]
        print(f"=== {name}: {r['killed']}/{r['total']} killed ({r['score']:.1f} %) in {r['wall_s']} s; "
              f"not killed: {len(r['not_killed'])} (diffs in {args.workdir / name / 'survivors.txt'})", flush=True)
    (args.workdir / "summary.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(f"\n{'module':12s} {'killed/total':>12s} {'score':>7s} {'wall':>7s}")
    for r in rows:
        print(f"{r['module']:12s} {r['killed']:>5d}/{r['total']:<6d} {r['score']:6.1f}% {r['wall_s']:>6d}s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
