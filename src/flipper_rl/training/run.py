"""The run skeleton: one training loop for every algorithm.

It owns, once: the run directory and ``config.json``, seeding (one
``SeedSequence`` for the networks, the env resets and the agent), the progress
bar, TensorBoard + CSV logs with the same names for every algorithm
(``train/*``, ``eval/*``, ``perf/*``), the evaluation schedule (through
:mod:`flipper_rl.control.evaluation`), best / last / per-evaluation checkpoints written
atomically, and resume. The algorithm is an :class:`~flipper_rl.agents.protocol.Agent`.

Checkpoints (``last.pt``) are written at episode ends when ``checkpoint_every``
steps or ``checkpoint_every_s`` seconds have passed or the agent reached a
milestone, and at the end; they hold what :mod:`flipper_rl.training.state` lists,
so a resumed run continues exactly as the uninterrupted one would. A run killed
before its first checkpoint resumes from its ``config.json`` (from step 0). A run
continued past its ``total_steps`` starts a new episode.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from flipper_rl.agents.common import set_torch_threads
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.policies.actor import PolicyController, env_action_fn
from flipper_rl.agents.protocol import Agent
from flipper_rl.agents.registry import algorithm
from flipper_rl.control.evaluation import FLIP_KEYS, SUCCESS_KEYS, info_flag
from flipper_rl.storage import BEST, EVALS, LAST, SUMMARY, save_checkpoint, write_json, writing
from flipper_rl.training.collect import SingleEnv, VectorEnvs
from flipper_rl.training.config import RunConfig
from flipper_rl.training.envs import make_env
from flipper_rl.training.evaluation import RunEvaluator
from flipper_rl.training.logger import RunLogger
from flipper_rl.training.runahead import RunAheadEnvs
from flipper_rl.training.rundir import RunDirLock, claim_run_dir, open_run_dir
from flipper_rl.training.state import RunState, last_checkpoint, restore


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
        RunDirError: ``out_dir`` already holds a run (of any kind) and ``resume`` is False, holds
            another kind of run, or another process is training it (a ``FileExistsError``).
        StorageError: The OS refused a write (a full disk, ...), naming the file.
        ValueError: A resume config that changes fixed fields; a config the env or agent refuses.
    """
    out = Path(out_dir)
    _, agent_cls = algorithm(cfg.algo)
    if cfg.loop.total_steps is None and not agent_cls.ends_itself:
        raise ValueError(f"total_steps=None: {cfg.algo} runs until total_steps; give a number")
    with RunDirLock(out) as lock:
        if resume and out.is_dir():
            lock.acquire()  # before reading: a live run's files are its own
        ckpt, note = open_run_dir(cfg, out, resume)
        # The envs (training and evaluation) and the agent are built before any file is written:
        # a request one of them refuses leaves the directory as it was.
        run = Run(cfg, out, agent_cls, ckpt)
        try:
            claim_run_dir(cfg, out, lock, resume, ckpt)
            if run.state.finished and run.done():
                return {**run.summary(), "note": f"{out} is already complete at step {run.state.step}; nothing to do"}
            run.loop(progress)
        finally:
            run.close()
    return {**run.summary(), "note": note}


class Run:
    """One run in progress: its config, agent, state, logs and envs (built by :func:`train`).

    Args:
        cfg: Run configuration.
        out: Run directory (written only once the run is claimed: :func:`~flipper_rl.training.rundir.claim_run_dir`).
        agent_cls: The algorithm's agent class.
        ckpt: The ``last.pt`` contents to continue from, or None to start at step 0.
    """

    def __init__(self, cfg: RunConfig, out: Path, agent_cls: type, ckpt: dict[str, Any] | None) -> None:
        self.cfg, self.out = cfg, out
        self.logger: RunLogger | None = None
        self.collector, self.evaluator = None, None
        self.env = make_env(cfg.env)
        try:
            # Built now, not at the first evaluation: eval_env_kwargs the env refuses are a refusal of
            # the request, before the run has written anything, not a crash after its first steps.
            self.evaluator = RunEvaluator(cfg.env)
            self._build(agent_cls, ckpt)
        except BaseException:
            self.close()
            raise

    def _build(self, agent_cls: type, ckpt: dict[str, Any] | None) -> None:
        cfg = self.cfg
        torch_ss, env_ss, agent_ss = np.random.SeedSequence(cfg.loop.seed).spawn(3)
        self.spec = ObsSpec.from_space(self.env.observation_space)
        self.to_env = env_action_fn(self.env.action_space)
        # auto = 1 thread: a 2nd thread speeds conv updates 1.6x on an idle 2-core machine but
        # slows them ~30x once another process (parallel run, evaluation) holds a core
        set_torch_threads(cfg.loop.torch_threads or 1)
        torch.manual_seed(int(torch_ss.generate_state(1)[0]))
        self.agent: Agent = agent_cls(cfg.agent, self.spec, self.env.action_space, agent_ss, cfg.env.env_id,
                                      cfg.loop.device)
        self.rng = np.random.default_rng(env_ss)
        self.state = RunState(next_eval=cfg.loop.eval_every, next_checkpoint=cfg.loop.checkpoint_every)
        if ckpt is not None:
            self.state = restore(ckpt, self.agent, self.rng)
        self.resumed, self._curriculum_ckpt = ckpt is not None, (ckpt or {}).get("curriculum")
        self.session_t0, self.wall_at_start = time.monotonic(), self.state.wall_s
        self.last_save_t = time.monotonic()
        self.window = _Window()

    # --- what a run is at any moment ---------------------------------------------------------
    def done(self) -> bool:
        """The agent ended the run, or the step budget is spent."""
        total = self.cfg.loop.total_steps
        return self.agent.finished or (total is not None and self.state.step >= total)

    def summary(self) -> dict[str, Any]:
        s = self.state
        return {"algo": self.cfg.algo, "steps": s.step, "episodes": s.episode, "updates": s.updates,
                "wall_s": round(s.wall_s, 1), "last_eval": s.last_eval}

    def policy(self):
        """The agent's deployable policy, with the env arguments its observations need."""
        deployed = self.agent.policy()
        deployed.env_kwargs = dict(self.cfg.env.env_kwargs)
        return deployed

    def _clock(self) -> None:
        self.state.wall_s = self.wall_at_start + time.monotonic() - self.session_t0

    # --- the loop -------------------------------------------------------------------------------
    def loop(self, progress: bool) -> None:
        """Collect and learn until done, then evaluate a last time and save everything."""
        cfg, state = self.cfg, self.state
        state.finished = False
        self.logger = RunLogger(self.out, resume_step=state.step if self.resumed else None)
        bar = tqdm(total=cfg.loop.total_steps, initial=state.step, unit="step", disable=not progress,
                   dynamic_ncols=True, smoothing=0.05, desc=cfg.algo)
        try:
            if cfg.loop.num_envs == 1:
                self.collector = SingleEnv(self.env, self.rng, self.to_env)
            else:
                self.env.close()  # the workers make their own
                vector = RunAheadEnvs if cfg.loop.vector_env == "runahead" else VectorEnvs
                self.collector = vector(lambda: make_env(cfg.env), cfg.loop.num_envs, self.rng, self.to_env, self.agent,
                                        cfg.loop.vector_env)
            if self._curriculum_ckpt is not None and cfg.env.curriculum:
                self.collector.curriculum_states(self._curriculum_ckpt)
            returns, lengths = np.zeros(self.collector.num_envs), np.zeros(self.collector.num_envs, int)
            while not self.done():
                for i, t in self.collector.step(self.agent, self.learn):
                    state.step += 1
                    returns[i] += t.reward
                    lengths[i] += 1
                    bar.update(1)
                    if state.step % cfg.loop.log_every == 0:
                        self.logger.log(state.step, self.window.row())
                        self.window = _Window()
                    if t.done:
                        self.episode_end(t, returns[i], int(lengths[i]))
                        bar.set_postfix(ep=state.episode, ret=f"{returns[i]:.1f}", refresh=False)
                        returns[i], lengths[i] = 0.0, 0
            if cfg.loop.eval_episodes > 0 and state.last_eval_step != state.step:
                self.evaluate()
            state.finished = True
            self.save_last()
            write_json(self.out / SUMMARY, _finite(self.summary()))
        finally:
            bar.close()

    def learn(self, n: int) -> None:
        """``n`` calls of the agent's update, timed and logged."""
        for _ in range(n):
            t0 = time.perf_counter()
            metrics = self.agent.update()
            self.window.add(metrics, time.perf_counter() - t0)
            self.state.updates += int(metrics.get("updates", 0))

    def episode_end(self, t, episode_return: float, episode_length: int) -> None:
        """Log the episode; evaluate and checkpoint when due (checkpoints only here: exact resume)."""
        cfg, state = self.cfg, self.state
        row = {"train/episode_return": episode_return, "train/episode_length": episode_length}
        for name, keys in (("train/success", SUCCESS_KEYS), ("train/flip", FLIP_KEYS)):
            flag = info_flag(t.info, keys)
            if flag is not None:
                row[name] = float(flag)
        if "curriculum_level" in t.info:  # a StairCurriculum: the level this episode was played at
            row["train/curriculum_level"] = float(t.info["curriculum_level"])
        self.logger.log(state.step, row)
        state.episode += 1
        due = state.next_eval is not None and state.step >= state.next_eval
        if cfg.loop.eval_episodes > 0 and (due or self.agent.milestone):
            self.evaluate()
        while state.next_eval is not None and state.next_eval <= state.step:
            state.next_eval += cfg.loop.eval_every
        milestone, self.agent.milestone = self.agent.milestone, False
        by_steps = state.next_checkpoint is not None and state.step >= state.next_checkpoint
        if by_steps or milestone or time.monotonic() - self.last_save_t >= cfg.loop.checkpoint_every_s:
            while state.next_checkpoint is not None and state.next_checkpoint <= state.step:
                state.next_checkpoint += cfg.loop.checkpoint_every
            self.save_last()

    # --- evaluation and checkpoints ---------------------------------------------------------------
    def evaluate(self) -> None:
        """Score the deterministic policy on the eval env; log it, snapshot it, keep the best."""
        cfg, state = self.cfg, self.state
        self._clock()
        deployed = self.policy()
        result, also, key = self.evaluator.evaluate(PolicyController(deployed), cfg.loop.eval_episodes,
                                                    cfg.loop.eval_seed)
        row = {"eval/return": result["mean_return"], "eval/length": result["mean_episode_steps"],
               "perf/wall_s": state.wall_s}
        for stat, name in (("success_rate", "success_rate"), ("flip_rate", "flip_rate"),
                           ("mean_sq_gyro", "sq_gyro"), ("mean_time_to_goal_s", "time_to_goal_s")):
            for prefix, scored in (("eval", result), *((f"eval/{t}", r) for t, r in also.items())):
                if scored[stat] is not None:
                    row[f"{prefix}/{name}"] = scored[stat]
        self.logger.log(state.step, row)
        state.last_eval, state.last_eval_step = result, state.step
        payload = {"policy": deployed.to_payload(), "eval": result, "step": state.step,
                   "wall_s": state.wall_s, "episodes": state.episode, **({"eval_also": also} if also else {})}
        with writing(self.out / EVALS, "evaluation snapshots"):
            (self.out / EVALS).mkdir(exist_ok=True)
        save_checkpoint(self.out / EVALS / f"step_{state.step:09d}.pt", {"kind": "eval", **payload})
        if state.best_key is None or key > state.best_key:
            state.best_key = key
            save_checkpoint(self.out / BEST, {"kind": "best", **payload})

    def save_last(self) -> None:
        """Write ``last.pt``: config, policy, the agent's full state, counters, every RNG, curricula."""
        self._clock()
        curriculum = self.cfg.env.curriculum and self.collector is not None
        curricula = self.collector.curriculum_states() if curriculum else None
        save_checkpoint(self.out / LAST, last_checkpoint(self.cfg.to_json(), self.policy().to_payload(), self.agent,
                                                         self.state, self.rng, curricula))
        self.last_save_t = time.monotonic()

    def close(self) -> None:
        try:
            if self.logger is not None:
                self.logger.close()  # may fail (a full disk): the envs and their workers are closed anyway
        finally:
            (self.collector or self.env).close()
            if self.evaluator is not None:
                self.evaluator.close()


def _finite(data: Any) -> Any:
    """``data`` with non-finite floats as None (strict JSON)."""
    if isinstance(data, dict):
        return {k: _finite(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_finite(v) for v in data]
    return None if isinstance(data, float) and not math.isfinite(data) else data
