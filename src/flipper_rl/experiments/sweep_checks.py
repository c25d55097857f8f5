"""The one validation of every run of a sweep spec: its config, envs, agent and directory.

:func:`~flipper_rl.experiments.sweep_spec.load_sweep` calls :func:`check_runs` before anything is
written or started, so a sweep that cannot run all its runs starts none.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from flipper_rl.experiments.sweep_run import SweepRun, one_line
from flipper_rl.storage import CONFIG, LAST
from flipper_rl.training.config import RunConfig


# --- the runs --------------------------------------------------------------------------------
def check_runs(runs: list[SweepRun]) -> None:
    """Refuse a sweep one of whose runs could not run to its end: the one validation of every task.

    Each run's config is built, its training and evaluation envs (and those of its final
    evaluation) made once per distinct set of arguments, and its directory compared with what is
    already there; nothing is written.

    Raises:
        ValueError: Naming the run (setting, seed, terrain), the bad value and what is allowed.
    """
    dirs: dict[str, SweepRun] = {}
    checked: dict[str, str | None] = {}  # the arguments of each env or agent made -> why it failed (None: it did not)
    for run in runs:
        where = f"[[runs]] {run.name!r} (seed {run.seed}{'' if run.terrain is None else f', terrain {run.terrain}'})"
        other = dirs.setdefault(run.out.name.casefold(), run)
        if other is not run:
            raise ValueError(f"{where}: its directory {run.out.name} is also that of [[runs]] {other.name!r}; "
                             "allowed: names whose run directories differ")
        try:
            _check_run(run, checked)
        except (ValueError, TypeError, KeyError, FileExistsError) as exc:
            # FileExistsError: the directory holds another kind of run (storage.RunDirError)
            raise ValueError(one_line(f"{where}: {exc}")) from None


def _check_run(run: SweepRun, checked: dict[str, str | None]) -> None:
    from flipper_rl.agents.policies.load import OBSERVATION_KWARGS
    from flipper_rl.agents.registry import algorithm
    from flipper_rl.training.envs import make_env

    cfg = run.config()
    if run.sb3 is None:
        env_id, kwargs = cfg.env.env_id, cfg.env.env_kwargs
        checks = [lambda: make_env(cfg.env).close(), lambda: make_env(cfg.env, evaluation=True).close(),
                  lambda: _agent_fits(cfg)]
        key: tuple = ("run", cfg.algo, _json(cfg.env), _json(cfg.agent))
        needs = {k: v for k, v in kwargs.items() if k in OBSERVATION_KWARGS}  # what its checkpoint will need
        if cfg.loop.total_steps is None and not algorithm(cfg.algo)[1].ends_itself:
            raise ValueError(f"total_steps=None: {cfg.algo} runs until total_steps; allowed: a number")
    else:
        env_id, kwargs = cfg.env_id, cfg.env_kwargs
        checks = [lambda: _make(env_id, kwargs).close(),
                  lambda: _make(env_id, {**kwargs, **cfg.eval_env_kwargs}).close()]
        key = ("sb3", env_id, _json(kwargs), _json(cfg.eval_env_kwargs))
        needs = {k: v for k, v in kwargs.items() if k != "terrain"}  # as run_one scores it
    flipper = env_id.startswith("flipper_rl/")
    if run.terrain is not None and not flipper:
        raise ValueError(f"[sweep] terrains={run.terrain!r} for env_id={env_id!r}, which has no terrain; allowed: "
                         "terrains with flipper_rl envs only")
    _once(checked, key, checks)
    if run.eval_episodes and flipper:
        for terrain in run.eval_terrains:  # the envs of the final evaluation, as run_one makes them
            _once(checked, ("eval", env_id, _json(needs), terrain),
                  [lambda t=terrain: _make(env_id, {**needs, "terrain": t}).close()])
    _check_dir(run, cfg)


def _json(value: Any) -> str:
    return json.dumps(dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value, sort_keys=True,
                      default=repr)


def _make(env_id: str, kwargs: dict[str, Any]):
    import gymnasium as gym

    import flipper_rl  # noqa: F401  (registers the package's envs)

    if env_id not in gym.registry:
        raise ValueError(f"env_id={env_id!r} is not a registered Gymnasium env")
    return gym.make(env_id, **kwargs)


def _agent_fits(cfg: RunConfig) -> None:
    """Build the run's agent for its env, as the trainer will (an algorithm refuses an env whose spaces it
    cannot act in: DQN a Box, DDPG a Discrete, DAgger an env without its expert), then drop it."""
    import numpy as np

    from flipper_rl.agents.obs import ObsSpec
    from flipper_rl.agents.registry import algorithm
    from flipper_rl.training.envs import make_env

    env = make_env(cfg.env)
    try:
        _, agent_cls = algorithm(cfg.algo)
        agent_cls(cfg.agent, ObsSpec.from_space(env.observation_space), env.action_space,
                  np.random.SeedSequence(cfg.loop.seed), cfg.env.env_id, cfg.loop.device)
    finally:
        env.close()


def _once(checked: dict[str, str | None], key: tuple, checks: list) -> None:
    """Run ``checks`` once per ``key`` (the runs of a sweep share envs); raise why one failed."""
    key = repr(key)
    if key not in checked:
        checked[key] = None
        for check in checks:
            try:
                check()
            except Exception as exc:  # whatever stops the env or agent being made would stop the run: a refusal
                checked[key] = one_line(exc) or type(exc).__name__
                break
    if checked[key] is not None:
        raise ValueError(f"its env or agent cannot be made: {checked[key]}")


def _check_dir(run: SweepRun, cfg) -> None:
    """Refuse a run directory the run cannot continue: another kind of run, or a checkpoint of a
    config the spec's cannot resume (the trainer would refuse it after Ray started)."""
    from flipper_rl.storage import SB3_CONFIG, SB3_MODEL
    from flipper_rl.training.rundir import check_run_dir

    if run.out.exists() and not run.out.is_dir():
        raise ValueError(f"{run.out} is not a directory; allowed: a run directory, or nothing there")
    if run.done:
        return
    if run.sb3 is not None:
        from flipper_rl.integrations.sb3.baseline import RESUME_MAY_CHANGE, resume_changes

        held = check_run_dir(run.out, SB3_CONFIG)
        saved = _saved(run.out / SB3_CONFIG, dict) if SB3_MODEL in held else None
        # the rule train_sb3 applies to a directory with a model, before Ray has started
        diff = resume_changes(saved, cfg) if saved is not None else []
        if diff:
            raise ValueError(f"{run.out} holds a model of another config ({', '.join(diff)} differ; only "
                             f"{', '.join(RESUME_MAY_CHANGE)} may change); allowed: the run's settings as they "
                             "were, or a new name to start it again")
        return
    from flipper_rl.training.rundir import check_resume

    held = check_run_dir(run.out, CONFIG)
    saved = _saved(run.out / CONFIG, RunConfig.from_json) if LAST in held else None
    if saved is not None:
        check_resume(cfg, saved)


def _saved(path: Path, parse):
    """The config a run directory saved, or None if it cannot be read (the trainer then compares the
    spec's with the checkpoint's own, or starts over: nothing for the sweep to refuse)."""
    try:
        return parse(json.loads(path.read_bytes().decode()))
    except (OSError, ValueError, TypeError, KeyError):
        return None
