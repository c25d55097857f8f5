"""Preset ``climb``: a flipper controller learned from the scripted expert with DAgger.

The paper's future work lists "imitation RL": learn from a teacher's demonstrations first.
Here the teacher is :class:`~flipper_rl.controllers.ScriptedController` (it reads the true
pose and the stair geometry); the student is the paper's actor network and sees only what a
real robot has: the two depth cameras, the IMU, its flipper angles and its previous action.
DAgger (Ross, Gordon & Bagnell 2011) fixes plain behaviour cloning's compounding errors: after
the first round, episodes are driven by the student (the expert's share decays as
``beta_decay ** iteration``), every visited state is labelled with the expert's action, and
the student is retrained on everything gathered so far.

Flights come from the ``train`` half of the random distribution (and ``standard`` for a
share of episodes); the ``heldout`` half is never visited in training.
"""

from __future__ import annotations

import dataclasses
import json
import time
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from flipper_rl import ENV_ID
from flipper_rl.agents.common import make_adam, set_torch_threads
from flipper_rl.agents.config import AgentConfig, parse_value
from flipper_rl.agents.imitation import DemoDataset, bc_epoch
from flipper_rl.agents.networks import Actor, ObsEncoder
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policy import Policy
from flipper_rl.controllers import ScriptedController
from flipper_rl.evaluation import run_episode, summarize
from flipper_rl.policies import PolicyController
from flipper_rl.terrain import PRESETS
from flipper_rl.training.checkpoint import (
    BEST,
    CONFIG,
    LAST,
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
    write_json,
)
from flipper_rl.training.logger import RunLogger


@dataclass
class ClimbConfig:
    """Everything that defines a DAgger run (preset ``climb``)."""

    seed: int = 0
    """Seed of every random draw (network init, flights, mixing, noise, minibatches)."""
    iterations: int = 12
    """DAgger rounds (collect, aggregate, retrain)."""
    episodes_per_iteration: int = 24
    """Episodes collected per round."""
    beta_decay: float = 0.5
    """Probability that the expert, not the student, acts at a step: beta_decay ** round."""
    action_noise_std: float = 0.1
    """Gaussian noise on executed actions (labels stay clean), for state diversity."""
    standard_fraction: float = 0.25
    """Share of training episodes on the ``standard`` flight; the rest on the ``train`` split."""
    epochs_per_iteration: int = 4
    """Passes over the aggregated data per round."""
    batch_size: int = 128
    """Minibatch size of the behaviour-cloning updates."""
    lr: float = 1e-3
    """Adam learning rate."""
    capacity: int = 200_000
    """Most samples kept."""
    net: str = "2d"
    """Conv branches of the actor (``2d`` or ``3d``)."""
    conv_filters: tuple[int, ...] = (16, 32)
    """Filters per conv layer."""
    vector_dim: int = 64
    """Width of the IMU / proprioception branches."""
    hidden: tuple[int, ...] = (256, 256, 128)
    """Dense layers after the branches."""
    proprioception: bool = True
    """The student also sees its flipper angles and previous action (False: cameras and IMU only)."""
    eval_episodes: int = 10
    """Evaluation episodes on ``standard`` after each round (student alone, no noise)."""
    eval_seed: int = 10_000_000
    """Seed of the first evaluation episode (fixed across rounds)."""
    torch_threads: int = 1
    """Torch intra-op threads. 1: on this 2-core machine a second thread that finds the other
    core busy (the env, another run) stalls every small forward pass (measured 0.07 -> 28 ms)."""

    def __post_init__(self) -> None:
        checks = {
            "iterations": self.iterations >= 1, "episodes_per_iteration": self.episodes_per_iteration >= 1,
            "beta_decay": 0.0 <= self.beta_decay <= 1.0, "action_noise_std": self.action_noise_std >= 0,
            "standard_fraction": 0.0 <= self.standard_fraction <= 1.0,
            "epochs_per_iteration": self.epochs_per_iteration >= 1, "batch_size": self.batch_size >= 1,
            "lr": 0 < self.lr < 1, "capacity": self.capacity >= 1, "net": self.net in ("2d", "3d"),
            "eval_episodes": self.eval_episodes >= 1, "torch_threads": self.torch_threads >= 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"{name}={getattr(self, name)!r} is not allowed (see ClimbConfig.{name})")

    def agent_config(self) -> AgentConfig:
        """The network description in the form every checkpoint loader reads."""
        return AgentConfig(net=self.net, conv_filters=self.conv_filters, vector_dim=self.vector_dim,
                           hidden=self.hidden, env_kwargs={"proprioception": self.proprioception},
                           reward="paper",
                           seed=self.seed)


def climb_config(seed: int | None = None, net: str | None = None, sets: list[str] | None = None
                 ) -> ClimbConfig:
    """A :class:`ClimbConfig` from CLI values: ``--seed``, ``--net`` and ``field=value`` strings.

    Raises:
        ValueError: Unknown field (naming the allowed ones) or a value of the wrong type / range.
    """
    hints = typing.get_type_hints(ClimbConfig)
    values: dict[str, Any] = {k: v for k, v in (("seed", seed), ("net", net)) if v is not None}
    for item in sets or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep:
            raise ValueError(f"--set expects field=value, got {item!r}")
        if name not in hints:
            raise ValueError(f"unknown climb field {name!r}; allowed: {', '.join(sorted(hints))}")
        values[name] = parse_value(name, hints[name], text.strip())
    return ClimbConfig(**values)


def _make_actor(cfg: ClimbConfig, spec: ObsSpec, action_dim: int) -> Actor:
    encoder = ObsEncoder(spec, cfg.net, cfg.conv_filters, cfg.vector_dim)
    return Actor(encoder, action_dim, cfg.hidden)


def _payload(cfg: ClimbConfig, spec: ObsSpec, env: gym.Env, actor: Actor) -> dict[str, Any]:
    return {
        "config": cfg.agent_config().to_json(), "climb_config": dataclasses.asdict(cfg),
        "obs_spec": spec.to_json(), "action_low": env.action_space.low.tolist(),
        "action_high": env.action_space.high.tolist(), "actor": actor.state_dict(),
    }


def _collect(env: gym.Env, actor: Actor, spec: ObsSpec, dataset: DemoDataset, beta: float,
             cfg: ClimbConfig, rng: np.random.Generator) -> int:
    """One episode: the expert labels every state; expert or student acts. Returns steps."""
    expert = ScriptedController()
    options = {"stairs": PRESETS["standard"]} if rng.random() < cfg.standard_fraction else None
    obs, _ = env.reset(seed=int(rng.integers(2**31)), options=options)
    base, steps = env.unwrapped, 0
    while True:
        label = expert.act(obs, base)
        dataset.add(obs, label)
        if rng.random() < beta:
            action = label
        else:
            with torch.inference_mode():
                action = actor(obs_to_tensors(spec, obs)).numpy()[0]
        action = np.clip(action + cfg.action_noise_std * rng.standard_normal(2), -1, 1).astype(np.float32)
        obs, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            return steps


def _evaluate(actor: Actor, spec: ObsSpec, env: gym.Env, cfg: ClimbConfig) -> dict[str, Any]:
    controller = PolicyController(Policy(actor, spec, env.action_space.low, env.action_space.high))
    results = [run_episode(env, controller, cfg.eval_seed + i, {"stairs": PRESETS["standard"]})
               for i in range(cfg.eval_episodes)]
    return summarize(results)


def train_climb(cfg: ClimbConfig, out_dir: Path | str, resume: bool = False) -> dict[str, Any]:
    """Run DAgger, writing ``config.json``, ``metrics.csv``, ``tb/``, ``best.pt`` and ``last.pt``.

    Args:
        cfg: Run configuration (ignored on resume except ``iterations``, which may be raised).
        out_dir: Run directory.
        resume: Continue the run in ``out_dir`` from its ``last.pt``.

    Returns:
        The last evaluation summary on ``standard`` plus run totals.
    """
    out = Path(out_dir)
    set_torch_threads(cfg.torch_threads)
    state: dict[str, Any] = {"iteration": 0, "env_steps": 0, "wall_s": 0.0, "best": None}
    if not resume and (out / LAST).exists():
        raise ValueError(f"{out} already holds a run; continue it with --resume {out} or pick a new --out")
    if resume:
        if not (out / LAST).is_file():
            raise CheckpointError(f"cannot resume: {out / LAST} does not exist")
        ckpt = load_checkpoint(out / LAST, require=("actor", "climb_config", "dataset", "optimizer", "rng"))
        saved = {k: (tuple(v) if isinstance(v, list) else v) for k, v in ckpt["climb_config"].items()}
        cfg = ClimbConfig(**{**saved, "iterations": max(cfg.iterations, saved["iterations"])})
    env_kwargs = {"proprioception": cfg.proprioception}
    env = gym.make(ENV_ID, terrain="train", **env_kwargs)
    eval_env = gym.make(ENV_ID, **env_kwargs)
    spec = ObsSpec.from_space(env.observation_space)
    torch.manual_seed(cfg.seed)
    actor = _make_actor(cfg, spec, env.action_space.shape[0])
    optimizer = make_adam(actor.parameters(), cfg.lr)
    dataset = DemoDataset(spec, env.action_space.shape[0], cfg.capacity)
    rng = np.random.default_rng(cfg.seed)
    if resume:
        actor.load_state_dict(ckpt["actor"])
        optimizer.load_state_dict(ckpt["optimizer"])
        dataset.load_state_dict(ckpt["dataset"])
        rng.bit_generator.state = ckpt["rng"]
        torch.set_rng_state(ckpt["torch_rng"])
        state = ckpt["state"]
    (out / "rounds").mkdir(parents=True, exist_ok=True)
    write_json(out / CONFIG, {"preset": "climb", **dataclasses.asdict(cfg)})
    logger = RunLogger(out, resume_step=state["env_steps"] if resume else None)
    summary: dict[str, Any] = {}
    bar = tqdm(total=cfg.iterations, initial=state["iteration"], desc="dagger", unit="round")
    try:
        while state["iteration"] < cfg.iterations:
            t0 = time.time()
            beta = cfg.beta_decay ** state["iteration"]
            for _ in range(cfg.episodes_per_iteration):
                state["env_steps"] += _collect(env, actor, spec, dataset, beta, cfg, rng)
            t_collect = time.time() - t0
            loss = float("nan")
            for _ in range(cfg.epochs_per_iteration):
                loss = bc_epoch(actor, optimizer, dataset, cfg.batch_size, rng)
            summary = _evaluate(actor, spec, eval_env, cfg)
            state["iteration"] += 1
            state["wall_s"] += time.time() - t0
            logger.log(state["env_steps"], {
                "losses/bc": loss, "charts/dataset_size": dataset.size, "charts/beta": beta,
                "eval/success": summary["success_rate"], "eval/flip": summary["flip_rate"],
                "eval/return": summary["mean_return"], "eval/sq_gyro": summary["mean_sq_gyro"],
                "perf/collect_s": t_collect, "perf/wall_s": state["wall_s"],
            })
            key = (summary["success_rate"], -summary["flip_rate"], summary["mean_return"])
            if state["best"] is None or key >= tuple(state["best"]):
                state["best"] = list(key)
                save_checkpoint(out / BEST, {**_payload(cfg, spec, env, actor), "eval": summary,
                                             "state": dict(state)})
            # Small (actor only): lets any round be evaluated afterwards (training curves).
            save_checkpoint(out / "rounds" / f"round_{state['iteration']:03d}.pt",
                            {**_payload(cfg, spec, env, actor), "eval": summary, "state": dict(state)})
            save_checkpoint(out / LAST, {
                **_payload(cfg, spec, env, actor), "optimizer": optimizer.state_dict(),
                "dataset": dataset.state_dict(), "rng": rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(), "state": dict(state), "eval": summary,
            })
            bar.update(1)
            bar.set_postfix(loss=f"{loss:.4f}", success=f"{summary['success_rate']:.2f}",
                            samples=dataset.size)
    finally:
        bar.close()
        logger.close()
    result = {**summary, "iterations": state["iteration"], "env_steps": state["env_steps"],
              "wall_s": round(state["wall_s"], 1)}
    write_json(out / "summary.json", result)
    return result


def main() -> None:  # pragma: no cover - manual entry for experiments
    import sys

    print(json.dumps(train_climb(ClimbConfig(), sys.argv[1] if len(sys.argv) > 1 else "runs/climb")))


if __name__ == "__main__":  # pragma: no cover
    main()
