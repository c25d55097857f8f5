"""The run skeleton: one training loop for every algorithm.

It owns, once: the run directory and ``config.json``, seeding (one
``SeedSequence`` for the networks, the env resets and the agent), the progress
bar, TensorBoard + CSV logs with the same names for every algorithm
(``train/*``, ``eval/*``, ``perf/*``), the evaluation schedule (through
:mod:`flipper_rl.evaluation`), best / last / per-evaluation checkpoints written
atomically, and resume. The algorithm is an :class:`~flipper_rl.agents.protocol.Agent`.

Checkpoints (``last.pt``) are written at episode ends when ``checkpoint_every``
steps or ``checkpoint_every_s`` seconds have passed or the agent reached a
milestone, and at the end; they hold
the agent's full state and every RNG, so a resumed run continues exactly as
the uninterrupted one would. A run killed before its first checkpoint resumes
from its ``config.json`` (from step 0). A run continued past its ``total_steps``
starts a new episode.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from flipper_rl.agents.common import set_torch_threads
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.policy import PolicyController, action_bounds
from flipper_rl.agents.protocol import Agent
from flipper_rl.agents.registry import algorithm
from flipper_rl.evaluation import FLIP_KEYS, SUCCESS_KEYS, evaluate_env, info_flag
from flipper_rl.storage import (
    BEST,
    CONFIG,
    EVALS,
    LAST,
    SUMMARY,
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
    write_json,
)
from flipper_rl.training.collect import SingleEnv, VectorEnvs
from flipper_rl.training.config import RunConfig
from flipper_rl.training.envs import make_env
from flipper_rl.training.logger import CSV_NAME, RunLogger

RESUME_KEYS = ("config", "agent", "run", "rng", "torch_rng")
"""Entries of ``last.pt``."""


@dataclass
class RunState:
    """Counters of a run (saved in ``last.pt``)."""

    step: int = 0
    episode: int = 0
    updates: int = 0
    wall_s: float = 0.0
    next_eval: int | None = None
    next_checkpoint: int | None = None
    last_eval_step: int = -1
    best_key: list[float] | None = None
    last_eval: dict[str, Any] | None = None
    finished: bool = False


class _Window:
    """Agent metrics and speed between two log rows."""

    def __init__(self) -> None:
        self.t0, self.steps, self.updates, self.update_s = time.perf_counter(), 0, 0, 0.0
        self.sums: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def add(self, metrics: dict[str, float], seconds: float) -> None:
        self.steps += 1
        self.update_s += seconds
        for k, v in metrics.items():
            if k == "updates":
                self.updates += int(v)
            else:
                self.sums[k] = self.sums.get(k, 0.0) + float(v)
                self.counts[k] = self.counts.get(k, 0) + 1

    def row(self) -> dict[str, float]:
        out = {"perf/env_steps_per_s": self.steps / max(time.perf_counter() - self.t0, 1e-9)}
        if self.updates:
            out["perf/updates_per_s"] = self.updates / max(self.update_s, 1e-9)
        out.update({f"train/{k}": v / self.counts[k] for k, v in self.sums.items()})
        return out


def _check_resume(given: RunConfig, saved: RunConfig) -> None:
    if given.algo != saved.algo:
        raise ValueError(f"cannot resume: the run is algo={saved.algo!r}, not {given.algo!r}")
    allowed = given.resume_may_change()
    got, had = given.leaves(), saved.leaves()
    diff = [p for p in had if p not in allowed
            and getattr(got[p][0], got[p][1].name) != getattr(had[p][0], had[p][1].name)]
    if diff:
        raise ValueError(f"cannot resume with a different config: {diff} differ from the saved run "
                         f"(only {list(allowed)} may change)")


def _open_run_dir(cfg: RunConfig, out: Path, resume: bool) -> tuple[dict[str, Any] | None, str]:
    """The checkpoint to resume from (None: start at step 0) and a note on what happens."""
    if not resume:
        for name in (LAST, CONFIG):
            if (out / name).exists():
                raise FileExistsError(f"{out} already holds a run ({name}); continue it with --resume {out} "
                                      "or pick a new directory")
        return None, f"new run in {out}"
    if (out / LAST).is_file():
        ckpt = load_checkpoint(out / LAST, require=RESUME_KEYS)
        _check_resume(cfg, RunConfig.from_json(ckpt["config"]))
        return ckpt, f"resuming {out} from step {ckpt['run']['step']}"
    if not (out / CONFIG).is_file():
        raise CheckpointError(f"cannot resume {out}: it holds neither {LAST} nor {CONFIG}")
    # Killed before its first checkpoint: nothing to continue, so start over from its config.
    for stale in (CSV_NAME, SUMMARY):
        (out / stale).unlink(missing_ok=True)
    for stale in ("tb", EVALS):
        shutil.rmtree(out / stale, ignore_errors=True)
    (out / BEST).unlink(missing_ok=True)
    return None, f"{out} has no checkpoint yet: starting it again from its {CONFIG} (step 0)"


def train(cfg: RunConfig, out_dir: Path | str, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Train ``cfg.algo`` per ``cfg``, writing the run to ``out_dir``.

    Args:
        cfg: Run configuration (saved as ``config.json``).
        out_dir: Run directory (created).
        resume: Continue the run in ``out_dir``; the config may differ only in
            :meth:`RunConfig.resume_may_change` (e.g. a larger ``total_steps``).
        progress: Show a progress bar (rate and ETA).

    Returns:
        Summary: ``algo``, ``steps``, ``episodes``, ``updates``, ``wall_s``, ``last_eval``
        (the final evaluation's summary or None), ``note`` (what the call did).

    Raises:
        CheckpointError: ``resume`` of a directory with nothing to resume, or a corrupt checkpoint.
        FileExistsError: ``out_dir`` already holds a run and ``resume`` is False.
        ValueError: A resume config that changes fixed fields; a config the env or agent refuses.
    """
    out = Path(out_dir)
    config_cls, agent_cls = algorithm(cfg.algo)
    if cfg.loop.total_steps is None and not getattr(agent_cls, "ends_itself", False):
        raise ValueError(f"total_steps=None: {cfg.algo} runs until total_steps; give a number")
    ckpt, note = _open_run_dir(cfg, out, resume)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / CONFIG, cfg.to_json())

    torch_ss, env_ss, agent_ss = np.random.SeedSequence(cfg.loop.seed).spawn(3)
    env = make_env(cfg.env)
    eval_env = None
    spec = ObsSpec.from_space(env.observation_space)
    low, high = action_bounds(env.action_space)
    # auto = 1 thread: a 2nd thread speeds conv updates 1.6x on an idle 2-core machine but
    # slows them ~30x once another process (parallel run, evaluation) holds a core
    set_torch_threads(cfg.loop.torch_threads or 1)
    torch.manual_seed(int(torch_ss.generate_state(1)[0]))
    agent: Agent = agent_cls(cfg.agent, spec, env.action_space, agent_ss, cfg.env.env_id, cfg.loop.device)
    rng = np.random.default_rng(env_ss)
    state = RunState(next_eval=cfg.loop.eval_every, next_checkpoint=cfg.loop.checkpoint_every)
    if ckpt is not None:
        agent.load_state_dict(ckpt["agent"])
        state = RunState(**ckpt["run"])
        rng.bit_generator.state = ckpt["rng"]
        torch.set_rng_state(ckpt["torch_rng"])

    def done() -> bool:
        total = cfg.loop.total_steps
        return agent.finished or (total is not None and state.step >= total)

    def summary() -> dict[str, Any]:
        return {"algo": cfg.algo, "steps": state.step, "episodes": state.episode, "updates": state.updates,
                "wall_s": round(state.wall_s, 1), "last_eval": state.last_eval}

    if state.finished and done():
        env.close()
        return {**summary(), "note": f"{out} is already complete at step {state.step}; nothing to do"}
    state.finished = False

    session_t0, wall_at_start = time.monotonic(), state.wall_s
    last_save_t = time.monotonic()

    def policy():
        deployed = agent.policy()
        deployed.env_kwargs = dict(cfg.env.env_kwargs)  # what its observations need (e.g. proprioception)
        return deployed

    def save_last() -> None:
        nonlocal last_save_t
        state.wall_s = wall_at_start + time.monotonic() - session_t0
        save_checkpoint(out / LAST, {
            "kind": "last", "config": cfg.to_json(), "policy": policy().to_payload(),
            "agent": agent.state_dict(), "run": dataclasses.asdict(state),
            "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state()})
        last_save_t = time.monotonic()

    def evaluate() -> None:
        nonlocal eval_env
        eval_env = eval_env or make_env(cfg.env, evaluation=True)
        state.wall_s = wall_at_start + time.monotonic() - session_t0
        deployed = policy()
        result, _ = evaluate_env(eval_env, PolicyController(deployed), cfg.loop.eval_episodes, cfg.loop.eval_seed)
        row = {"eval/return": result["mean_return"], "eval/length": result["mean_episode_steps"],
               "perf/wall_s": state.wall_s}
        for key, name in (("success_rate", "success_rate"), ("flip_rate", "flip_rate"),
                          ("mean_sq_gyro", "sq_gyro"), ("mean_time_to_goal_s", "time_to_goal_s")):
            if result[key] is not None:
                row[f"eval/{name}"] = result[key]
        logger.log(state.step, row)
        state.last_eval, state.last_eval_step = result, state.step
        payload = {"policy": deployed.to_payload(), "eval": result, "step": state.step,
                   "wall_s": state.wall_s, "episodes": state.episode}
        (out / EVALS).mkdir(exist_ok=True)
        save_checkpoint(out / EVALS / f"step_{state.step:09d}.pt", {"kind": "eval", **payload})
        key = [result["success_rate"] or 0.0, -(result["flip_rate"] or 0.0), result["mean_return"]]
        if state.best_key is None or key > state.best_key:
            state.best_key = key
            save_checkpoint(out / BEST, {"kind": "best", **payload})

    logger = RunLogger(out, resume_step=state.step if ckpt is not None else None)
    bar = tqdm(total=cfg.loop.total_steps, initial=state.step, unit="step", disable=not progress,
               dynamic_ncols=True, smoothing=0.05, desc=cfg.algo)
    window = _Window()

    def learn(n: int) -> None:
        for _ in range(n):
            t0 = time.perf_counter()
            metrics = agent.update()
            window.add(metrics, time.perf_counter() - t0)
            state.updates += int(metrics.get("updates", 0))

    collector: SingleEnv | VectorEnvs | None = None
    try:
        if cfg.loop.num_envs == 1:
            collector = SingleEnv(env, rng, low, high)
        else:
            env.close()  # the workers make their own
            collector = VectorEnvs(lambda: make_env(cfg.env), cfg.loop.num_envs, rng, low, high, agent)
        returns, lengths = np.zeros(collector.num_envs), np.zeros(collector.num_envs, int)
        while not done():
            for i, t in collector.step(agent, learn):
                state.step += 1
                returns[i] += t.reward
                lengths[i] += 1
                bar.update(1)
                if state.step % cfg.loop.log_every == 0:
                    logger.log(state.step, window.row())
                    window = _Window()
                if not t.done:
                    continue
                row = {"train/episode_return": returns[i], "train/episode_length": lengths[i]}
                for name, keys in (("train/success", SUCCESS_KEYS), ("train/flip", FLIP_KEYS)):
                    flag = info_flag(t.info, keys)
                    if flag is not None:
                        row[name] = float(flag)
                logger.log(state.step, row)
                state.episode += 1
                bar.set_postfix(ep=state.episode, ret=f"{returns[i]:.1f}", refresh=False)
                returns[i], lengths[i] = 0.0, 0
                due = state.next_eval is not None and state.step >= state.next_eval
                if cfg.loop.eval_episodes > 0 and (due or agent.milestone):
                    evaluate()
                while state.next_eval is not None and state.next_eval <= state.step:
                    state.next_eval += cfg.loop.eval_every
                milestone, agent.milestone = agent.milestone, False
                by_steps = state.next_checkpoint is not None and state.step >= state.next_checkpoint
                if by_steps or milestone or time.monotonic() - last_save_t >= cfg.loop.checkpoint_every_s:
                    while state.next_checkpoint is not None and state.next_checkpoint <= state.step:
                        state.next_checkpoint += cfg.loop.checkpoint_every
                    save_last()
        if cfg.loop.eval_episodes > 0 and state.last_eval_step != state.step:
            evaluate()
        state.finished = True
        save_last()
        write_json(out / SUMMARY, _finite(summary()))
    finally:
        bar.close()
        logger.close()
        (collector or env).close()
        if eval_env is not None:
            eval_env.close()
    return {**summary(), "note": note}


def _finite(data: Any) -> Any:
    """``data`` with non-finite floats as None (strict JSON)."""
    if isinstance(data, dict):
        return {k: _finite(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_finite(v) for v in data]
    return None if isinstance(data, float) and not math.isfinite(data) else data
