"""Property test over every config field of every algorithm: refused by name, or accepted and runs.

For each leaf field of each registered algorithm's run config, Hypothesis draws values
(in range, at the edges, and wild: NaN, infinities, negatives, huge numbers, wrong types).
Each value must either be refused with a ValueError whose message names the field, or be
accepted, after which a tiny run (a few env steps and at least one training update where
the algorithm's schedule allows it) must end with finite numbers in every log row.
Fields that only scale the run's duration are capped for the run (after validation).
"""

from __future__ import annotations

import csv
import math
import signal
import typing

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from flipper_rl.agents.registry import ALGORITHMS
from flipper_rl.training.config import make_config
from flipper_rl.training.overrides import replace_fields
from flipper_rl.training.run import train
from flipper_rl.validation import field_bounds, optional_inner

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py

SMOKE = {  # a small run per algorithm: (preset or None, typed overrides by dotted path)
    "ddpg": (None, {"env.env_id": SYNTH_ID, "env.env_kwargs": {"episode_len": 10},
                    "agent.learning_starts": 5, "agent.batch_size": 4, "agent.buffer_size": 64,
                    "agent.network.hidden": (8,), "agent.network.conv_filters": (2,), "agent.network.vector_dim": 4}),
    "dagger": ("climb", {"env.max_episode_steps": 8, "agent.episodes_per_iteration": 1, "agent.iterations": 1,
                         "agent.epochs_per_iteration": 1, "agent.batch_size": 8, "agent.network.hidden": (8,),
                         "agent.network.conv_filters": (2,), "agent.network.vector_dim": 4}),
    "rdagger": (None, {"env.env_kwargs": {"terrain": "train", "proprioception": True}, "env.max_episode_steps": 8,
                       "agent.episodes_per_iteration": 1, "agent.iterations": 1, "agent.epochs_per_iteration": 1,
                       "agent.batch_size": 4, "agent.burn_in": 2, "agent.train_len": 3, "agent.lstm_hidden": 4,
                       "agent.capacity": 64, "agent.network.hidden": (8,), "agent.network.conv_filters": (2,),
                       "agent.network.vector_dim": 4}),
    "rsac": (None, {"env.env_id": SYNTH_ID, "env.env_kwargs": {"episode_len": 10, "privileged": True},
                    "agent.learning_starts": 5, "agent.batch_size": 4, "agent.buffer_size": 64,
                    "agent.burn_in": 2, "agent.train_len": 3, "agent.lstm_hidden": 4, "agent.network.hidden": (8,),
                    "agent.network.conv_filters": (2,), "agent.network.vector_dim": 4}),
    "distil": ("teacher-student", {"env.env_id": SYNTH_ID, "env.env_kwargs": {"episode_len": 10, "privileged": True},
                                   "env.eval_env_kwargs": {}, "agent.teacher_steps": 12,
                                   "agent.teacher.learning_starts": 5, "agent.teacher.batch_size": 4,
                                   "agent.teacher.buffer_size": 64, "agent.teacher.network.hidden": (8,),
                                   "agent.teacher.network.vector_dim": 4, "agent.student.iterations": 1,
                                   "agent.student.episodes_per_iteration": 1, "agent.student.epochs_per_iteration": 1,
                                   "agent.student.batch_size": 8, "agent.student.network.hidden": (8,),
                                   "agent.student.network.conv_filters": (2,), "agent.student.network.vector_dim": 4}),
    "dqn": (None, {"env.env_id": "CartPole-v1", "agent.learning_starts": 5, "agent.batch_size": 4,
                   "agent.buffer_size": 64, "agent.network.hidden": (8,), "agent.network.vector_dim": 4}),
}
"""Algorithms not listed here run their DDPG-like smoke (same env, same budget fields)."""
NESTED = {"distil": ("agent.teacher.", "agent.student.")}
"""Sub-configs an algorithm borrows from another (distil: SAC's and DAgger's): their fields are drawn in
that algorithm's own cases, by the same dataclasses, so here only the borrowing algorithm's own fields."""
LOOP = {"loop.total_steps": 24, "loop.eval_every": 12, "loop.eval_episodes": 1, "loop.log_every": 4,
        "loop.checkpoint_every": 12, "loop.torch_threads": 1}
CAPS = {"loop.total_steps": 24, "loop.num_envs": 2, "loop.eval_episodes": 1, "loop.torch_threads": 2,
        "env.max_episode_steps": 12,
        "agent.iterations": 1, "agent.episodes_per_iteration": 2, "agent.epochs_per_iteration": 2,
        "agent.learning_starts": 12, "agent.buffer_size": 256, "agent.capacity": 256, "agent.batch_size": 16,
        "agent.network.hidden": None, "agent.network.vector_dim": 32, "agent.network.conv_filters": None}
"""Duration-scaling fields: the run uses min(value, cap) (None: at most 2 entries of at most 32). Not capped on
purpose: ``updates_per_step`` (an accepted huge value hangs a real run, so it must hang here and time out)."""
RUN_TIMEOUT_S = 600
"""A hang guard, not a speed check: a smoke run takes seconds (the slowest accepted value, rsac at 64
updates per step, about 20 s on a quiet machine and over 60 s on a loaded one), an accepted value that
hangs (a bound that lets millions of updates per step through) takes hours, so the guard sits an order
of magnitude above the slowest legitimate run and still far below a hang."""


def _strategy(tp, limits):
    inner = optional_inner(tp)
    if inner is not None:
        return st.one_of(st.none(), _strategy(inner, limits))
    lo = limits.get("ge", limits.get("gt"))
    hi = limits.get("le", limits.get("lt"))
    wild_numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
                             st.sampled_from([0, -1, 1, 0.5, -0.0, 2**31, 1e300]))
    wrong_types = st.one_of(st.text(max_size=4), st.lists(st.integers(), max_size=2), st.booleans())
    if typing.get_origin(tp) is typing.Literal:
        return st.one_of(st.sampled_from(typing.get_args(tp)), st.text(max_size=4), wild_numbers)
    if tp is bool:
        return st.one_of(st.booleans(), st.integers(0, 2), st.text(max_size=3))
    if tp in (int, float):
        in_range = (st.integers(int(math.ceil(lo if lo is not None else -1000)),
                                int(min(hi if hi is not None else 10**6, (lo or 0) + 10**6)))
                    if tp is int else st.floats(lo if lo is not None else -1e3, hi if hi is not None else 1e3))
        return st.one_of(in_range, wild_numbers, wrong_types)
    if typing.get_origin(tp) is tuple:
        elem = st.integers(1, 64)
        return st.one_of(st.lists(elem, min_size=1, max_size=3).map(tuple),
                         st.lists(st.integers(-5, 10**5), max_size=7).map(tuple), wrong_types, wild_numbers)
    if tp is dict or typing.get_origin(tp) is dict:
        keys = st.sampled_from(["episode_len", "terrain", "proprioception", "bogus"])
        return st.one_of(st.just({}), st.dictionaries(keys, st.one_of(st.integers(-3, 40), st.text(max_size=3),
                                                                       st.booleans()), max_size=2), wrong_types)
    if tp is str:
        return st.one_of(st.sampled_from(["cpu", "cuda", SYNTH_ID, "Pendulum-v1", "flipper_rl/FlipperStairs-v0"]),
                         st.text(max_size=6), wild_numbers)
    raise AssertionError(f"no strategy for {tp!r}")


def _cases():
    for algo in ALGORITHMS:
        preset, overrides = SMOKE.get(algo, (None, SMOKE["ddpg"][1]))
        base = make_config(preset, None if preset else algo, overrides={**LOOP, **overrides})
        for path, (owner, f) in base.leaves().items():
            if path.startswith(NESTED.get(algo, ())):
                continue
            hint = typing.get_type_hints(type(owner))[f.name]
            yield pytest.param(algo, path, hint, field_bounds(f), id=f"{algo}:{path}")


def _capped(path, value):
    cap = CAPS.get(path, "none")
    if cap == "none" or value is None:
        return value
    if cap is None:  # a layer-size tuple
        return tuple(min(v, 32) for v in value[:2])
    return min(value, cap)


@pytest.mark.parametrize(("algo", "path", "hint", "limits"), list(_cases()))
def test_every_field_is_refused_by_name_or_runs(algo, path, hint, limits, tmp_path_factory):
    preset, overrides = SMOKE.get(algo, (None, SMOKE["ddpg"][1]))
    base = make_config(preset, None if preset else algo, overrides={**LOOP, **overrides})
    name = path.rsplit(".", 1)[-1]

    @settings(max_examples=3, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
    @given(value=_strategy(hint, limits))
    def check(value):
        _check(value)

    def _check(value):
        try:
            cfg = replace_fields(base, {path: value})
        except ValueError as exc:
            assert name in str(exc), f"{path}={value!r} refused without naming it: {exc}"
            return
        run_cfg = replace_fields(cfg, {path: _capped(path, getattr(*_owner(cfg, path)))})
        run_dir = tmp_path_factory.mktemp("run")

        def hung(signum, frame):
            raise TimeoutError(f"{path}={value!r} was accepted and the run hangs")

        previous = signal.signal(signal.SIGALRM, hung)
        signal.alarm(RUN_TIMEOUT_S)
        try:
            summary = train(run_cfg, run_dir, progress=False)
        except ValueError as exc:  # refused only once the env or agent exists: must still name it
            named = [name] + (list(value) if isinstance(value, dict) else [])
            assert any(str(n) in str(exc) for n in named), f"{path}={value!r}: {exc}"
            return
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)
        total, envs = run_cfg.loop.total_steps, run_cfg.loop.num_envs
        # dagger may end first; n envs step together, so a run may pass its budget by < n steps
        within_budget = total is not None and total <= summary["steps"] < total + envs
        assert within_budget or summary["episodes"] >= 1
        with open(run_dir / "metrics.csv", newline="") as f:
            values = [float(row[2]) for row in list(csv.reader(f))[1:]]
        assert all(math.isfinite(v) for v in values), f"{path}={value!r} logged non-finite numbers"

    for edge in _edges(hint, limits):  # always tried, whatever the random draws are
        check = example(value=edge)(check)
    check()


def _edges(tp, limits):
    """The bounds, just past them, and the classic bad numbers, for number fields."""
    inner = optional_inner(tp)
    tp = inner if inner is not None else tp
    if tp not in (int, float):
        return []
    out = [float("nan"), float("inf"), -1, 1e300 if tp is float else 10**15]
    for key in ("ge", "gt", "le", "lt"):
        bound = limits.get(key)
        if bound is not None:
            step = 1 if tp is int else max(abs(bound) * 1e-6, 1e-12)
            out += [bound, bound - step if key in ("ge", "gt") else bound + step]  # the edge, and just past it
    return [int(v) if tp is int and math.isfinite(v) and float(v).is_integer() else v for v in out]


def _owner(cfg, path):
    owner, f = cfg.leaves()[path]
    return owner, f.name
