"""Online, synchronous DDPG training (Algorithm 1) with logging, evaluation and resume.

Each env step: act (policy + exploration noise, or uniform random before
``learning_starts`` when ``random_warmup``), store the transition, then run
``updates_per_step`` gradient updates on replay minibatches. At episode ends
(only there, so a resumed run restarts exactly where the saved one stood): log
the episode, evaluate the deterministic policy on fixed seeds when due (best
checkpoint), and write the resumable ``last.pt`` when due.

Every random draw comes from ``config.seed`` through a SeedSequence: network
init (torch), replay sampling (its torch Generator), exploration noise and
warm-up actions / episode reset seeds (numpy Generators). All of them are in
``last.pt``, so resuming reproduces the uninterrupted run bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from flipper_rl.agents.common import set_torch_threads
from flipper_rl.agents.config import AgentConfig
from flipper_rl.agents.ddpg import DDPG
from flipper_rl.agents.noise import make_noise
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policy import FLIP_KEYS, SUCCESS_KEYS, Policy, evaluate_env, info_flag
from flipper_rl.agents.policy import scale_action as _scale
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.training.checkpoint import (
    BEST,
    CONFIG,
    LAST,
    load_checkpoint,
    save_checkpoint,
    write_json,
)
from flipper_rl.training.envs import action_bounds, make_env
from flipper_rl.training.logger import RunLogger

RESUME_MAY_CHANGE = ("total_steps", "eval_every", "eval_episodes", "checkpoint_every",
                     "log_every", "torch_threads")
"""Config fields a resumed run may change; any other difference is an error."""
RESUME_KEYS = ("config", "agent", "replay", "noise", "trainer", "rng", "torch_rng")


@dataclass
class TrainState:
    """Counters of a run (saved in ``last.pt``)."""

    step: int = 0
    episode: int = 0
    update_credit: float = 0.0
    best_eval_return: float = -math.inf
    next_eval: int = 0
    next_checkpoint: int = 0


class _Window:
    """Loss and speed statistics between two log rows."""

    def __init__(self) -> None:
        self.t0, self.steps, self.updates, self.update_s = time.perf_counter(), 0, 0, 0.0
        self.sums: dict[str, float] = {}

    def add(self, stats: dict[str, torch.Tensor]) -> None:
        for k, v in stats.items():
            self.sums[k] = self.sums.get(k, 0.0) + float(v)

    def row(self) -> dict[str, float]:
        wall = max(time.perf_counter() - self.t0, 1e-9)
        out = {"perf/env_steps_per_s": self.steps / wall}
        if self.updates:
            out["perf/updates_per_s"] = self.updates / max(self.update_s, 1e-9)
            names = {"critic_loss": "losses/critic", "actor_loss": "losses/actor",
                     "q_mean": "losses/q_mean"}
            out.update({names[k]: v / self.updates for k, v in self.sums.items()})
        return out


def _resume_config(given: AgentConfig, saved: AgentConfig) -> AgentConfig:
    diff = [f.name for f in dataclasses.fields(AgentConfig)
            if getattr(given, f.name) != getattr(saved, f.name) and f.name not in RESUME_MAY_CHANGE]
    if diff:
        raise ValueError(f"cannot resume with a different config: fields {diff} differ from the "
                         f"saved run (only {list(RESUME_MAY_CHANGE)} may change)")
    return given


def _seeds(seed: int) -> dict[str, Any]:
    torch_ss, replay_ss, noise_ss, env_ss = np.random.SeedSequence(seed).spawn(4)
    return {"torch": int(torch_ss.generate_state(1)[0]),
            "replay": int(replay_ss.generate_state(1)[0]),
            "noise": np.random.default_rng(noise_ss), "rng": np.random.default_rng(env_ss)}


def train(config: AgentConfig, out_dir: Path | str, resume: bool = False,
          progress: bool = True) -> dict[str, Any]:
    """Train DDPG per ``config``, writing the run to ``out_dir``.

    Args:
        config: Run configuration (saved as ``config.json``).
        out_dir: Run directory (created).
        resume: Continue from ``out_dir/last.pt``; the config may differ only in
            :data:`RESUME_MAY_CHANGE` (e.g. a larger ``total_steps``).
        progress: Show a tqdm bar (rate and ETA).

    Returns:
        Summary: ``steps``, ``episodes``, ``updates``, ``best_eval_return``,
        ``last_eval`` (dict or None), ``wall_s``, ``replay_bytes_per_transition``.

    Raises:
        CheckpointError: ``resume`` with a missing or corrupt checkpoint.
        FileExistsError: ``out_dir`` already holds a run and ``resume`` is False.
        ValueError: A resume config that changes fixed fields.
    """
    out = Path(out_dir)
    ckpt = None
    if resume:
        ckpt = load_checkpoint(out / LAST, require=RESUME_KEYS)
        config = _resume_config(config, AgentConfig.from_json(ckpt["config"]))
    elif (out / LAST).exists():
        raise FileExistsError(f"{out} already holds a run ({LAST}); resume it or pick a new dir")
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / CONFIG, config.to_json())

    seeds = _seeds(config.seed)
    env, eval_env = make_env(config), None
    spec = ObsSpec.from_space(env.observation_space)
    low, high = action_bounds(env.action_space)
    # auto = 1 thread: a 2nd thread speeds conv updates 1.6x on an idle 2-core machine but
    # slows them ~30x once another process (parallel run, evaluation) holds a core
    set_torch_threads(config.torch_threads or 1)
    torch.manual_seed(seeds["torch"])
    agent = DDPG(spec, len(low), config)
    buffer = ReplayBuffer(spec, len(low), config.buffer_size, seed=seeds["replay"],
                          memory_format=agent.memory_format, device=config.device)
    noise = make_noise(config.noise, len(low), seeds["noise"], sigma=config.noise_sigma,
                       theta=config.noise_theta, dt=config.noise_dt, mu=config.noise_mu)
    rng = seeds["rng"]
    state = TrainState(next_eval=config.eval_every, next_checkpoint=config.checkpoint_every)
    if ckpt is not None:
        agent.load_state_dict(ckpt["agent"])
        buffer.load_state_dict(ckpt["replay"])
        noise.load_state_dict(ckpt["noise"])
        state = TrainState(**ckpt["trainer"])
        rng.bit_generator.state = ckpt["rng"]
        torch.set_rng_state(ckpt["torch_rng"])
    meta = {"config": config.to_json(), "obs_spec": spec.to_json(),
            "action_low": low.tolist(), "action_high": high.tolist()}

    saved_at = -1

    def save_last() -> None:
        nonlocal saved_at
        saved_at = state.step
        save_checkpoint(out / LAST, {
            **meta, "kind": "last", "actor": agent.actor.state_dict(),
            "agent": agent.state_dict(), "replay": buffer.state_dict(),
            "noise": noise.state_dict(), "trainer": dataclasses.asdict(state),
            "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state()})

    def evaluate() -> dict[str, Any]:
        nonlocal eval_env
        eval_env = eval_env or make_env(config)
        result = evaluate_env(Policy(agent.actor, spec, low, high, config.device), eval_env,
                              config.eval_episodes, config.eval_seed)
        agent.actor.train()
        row = {"eval/return": result["mean_return"], "eval/length": result["mean_length"]}
        if "success_rate" in result:
            row["eval/success"] = result["success_rate"]
        if "flip_rate" in result:
            row["eval/flips"] = result["flip_rate"]
        logger.log(state.step, row)
        if result["mean_return"] > state.best_eval_return:
            state.best_eval_return = result["mean_return"]
            save_checkpoint(out / BEST, {**meta, "kind": "best", "step": state.step,
                                         "actor": agent.actor.state_dict(),
                                         "critic": agent.critic.state_dict(), "eval": result})
        return result

    logger = RunLogger(out, resume_step=state.step if ckpt is not None else None)
    bar = tqdm(total=config.total_steps, initial=state.step, unit="step", disable=not progress,
               dynamic_ncols=True, smoothing=0.05)
    window, t_start, last_eval, last_eval_step = _Window(), time.perf_counter(), None, -1
    obs, ep_return, ep_len = None, 0.0, 0
    try:
        while state.step < config.total_steps:
            if obs is None:  # reset lazily so a checkpoint at an episode end resumes exactly
                obs, _ = env.reset(seed=int(rng.integers(2**31)))
                noise.reset()
                ep_return, ep_len = 0.0, 0
            if config.random_warmup and state.step < config.learning_starts:
                action = rng.uniform(-1.0, 1.0, len(low)).astype(np.float32)
            else:
                mu = agent.act(obs_to_tensors(spec, obs, agent.device))
                action = np.clip(mu + noise.sample(), -1.0, 1.0).astype(np.float32)
            next_obs, reward, terminated, truncated, info = env.step(_scale(action, low, high))
            buffer.add(obs, action, float(reward), next_obs, terminated, truncated)
            obs, state.step = next_obs, state.step + 1
            ep_return, ep_len = ep_return + float(reward), ep_len + 1
            window.steps += 1
            bar.update(1)

            if state.step >= config.learning_starts and len(buffer) >= config.batch_size:
                state.update_credit += config.updates_per_step
                t0 = time.perf_counter()
                while state.update_credit >= 1.0:
                    window.add(agent.update(buffer.sample(config.batch_size)))
                    state.update_credit -= 1.0
                    window.updates += 1
                window.update_s += time.perf_counter() - t0
            if state.step % config.log_every == 0:
                logger.log(state.step, {**window.row(), "charts/replay_size": len(buffer)})
                window = _Window()

            if terminated or truncated:
                row = {"charts/episode_return": ep_return, "charts/episode_length": ep_len}
                success, flipped = info_flag(info, SUCCESS_KEYS), info_flag(info, FLIP_KEYS)
                if success is not None:
                    row["charts/success"] = float(success)
                if flipped is not None:
                    row["charts/flips"] = float(flipped)
                logger.log(state.step, row)
                state.episode, obs = state.episode + 1, None
                bar.set_postfix(ep=state.episode, ret=f"{ep_return:.1f}", refresh=False)
                if state.step >= state.next_eval and config.eval_episodes > 0:
                    last_eval, last_eval_step = evaluate(), state.step
                    while state.next_eval <= state.step:
                        state.next_eval += config.eval_every
                if state.step >= state.next_checkpoint:
                    while state.next_checkpoint <= state.step:
                        state.next_checkpoint += config.checkpoint_every
                    save_last()
        if config.eval_episodes > 0 and last_eval_step != state.step:
            last_eval = evaluate()
            saved_at = -1  # the evaluation may have raised best_eval_return
        if saved_at != state.step:
            save_last()
    finally:
        bar.close()
        logger.close()
        env.close()
        if eval_env is not None:
            eval_env.close()
    return {"steps": state.step, "episodes": state.episode, "updates": agent.n_updates,
            "best_eval_return": state.best_eval_return, "last_eval": last_eval,
            "wall_s": time.perf_counter() - t_start,
            "replay_bytes_per_transition": buffer.bytes_per_transition}
