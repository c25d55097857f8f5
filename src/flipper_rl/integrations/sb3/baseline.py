"""Stable-Baselines3 baselines (PPO, SAC, TD3) on this project's envs, logged like the project's runs.

SB3 drives its own training loop, so it does not fit the step-by-step Agent seam; this module
runs it with the package's features extractor (:class:`~flipper_rl.integrations.sb3.extractor.FlipperFeaturesExtractor`,
without which SB3 flattens each depth stack into an MLP), evaluates it every ``eval_every`` env
steps with the project's one evaluation (:func:`~flipper_rl.control.evaluation.evaluate_env`), logs the
same metric names (``eval/success_rate``, ``eval/return``, ``perf/wall_s``, ...) to the same
``metrics.csv`` / TensorBoard, and saves ``model.zip`` at each evaluation. A run directory of it
has ``sb3_config.json`` instead of ``config.json``; ``flipper-rl sweep`` runs it for ``[[runs]]``
with ``sb3 = "PPO"`` (or SAC, TD3), and ``flipper-rl report`` reads it like any run.

Resume: a killed run continues from its last ``model.zip`` (and, off-policy, ``replay.pkl``);
the env steps since that save are done again, and unlike the project's own runs it is not bit
exact (SB3 does not save its RNG states).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

from flipper_rl.storage import (
    SB3_CONFIG,
    SB3_MODEL,
    SB3_REPLAY,
    SB3_STATE,
    RunDirError,
    atomic_path,
    write_json,
    writing,
)
from flipper_rl.training.rundir import RunDirLock, check_run_dir, clear_run, create_exclusive
from flipper_rl.validation import bounds, check_choice, validate_fields

MODEL = SB3_MODEL
REPLAY = SB3_REPLAY
ALGOS = ("PPO", "SAC", "TD3")
RESUME_MAY_CHANGE = ("total_steps", "eval_every", "eval_episodes", "torch_threads")
"""Fields a continued baseline run may change (a longer run, another evaluation schedule)."""


@dataclass
class SB3Config:
    """What an SB3 baseline run trains, on which env, and how it is scored."""

    algo: str = "SAC"
    """``PPO``, ``SAC`` or ``TD3``."""
    env_id: str = "flipper_rl/FlipperStairs-v0"
    env_kwargs: dict = field(default_factory=lambda: {"terrain": "train", "proprioception": True})
    eval_env_kwargs: dict = field(default_factory=lambda: {"terrain": "standard"})
    total_steps: int = field(default=50_000, metadata=bounds(ge=1, le=1_000_000_000))
    seed: int = field(default=0, metadata=bounds(ge=0, le=2**31 - 1))
    eval_every: int = field(default=5000, metadata=bounds(ge=1, le=1_000_000_000))
    eval_episodes: int = field(default=5, metadata=bounds(ge=1, le=10_000))
    eval_seed: int = field(default=10_000_000, metadata=bounds(ge=0, le=2**31 - 1))
    conv_filters: tuple[int, ...] = field(default=(8, 16), metadata=bounds(ge=1, le=512, min_len=1, max_len=4))
    vector_dim: int = field(default=32, metadata=bounds(ge=1, le=4096))
    net_arch: tuple[int, ...] = field(default=(128, 128), metadata=bounds(ge=1, le=4096, min_len=1, max_len=6))
    buffer_size: int = field(default=100_000, metadata=bounds(ge=1, le=2_000_000))
    """Replay capacity (SAC, TD3)."""
    learning_starts: int = field(default=1000, metadata=bounds(ge=0, le=1_000_000_000))
    """Env steps before the first update (SAC, TD3)."""
    torch_threads: int = field(default=1, metadata=bounds(ge=1, le=256))

    def __post_init__(self) -> None:
        validate_fields(self)
        check_choice("algo", self.algo, ALGOS)


class SB3Controller:
    """An SB3 model as an evaluation controller (deterministic actions)."""

    def __init__(self, model) -> None:
        self.model = model

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs, env):
        action, _ = self.model.predict(obs, deterministic=True)
        return action


def _policy_kwargs(cfg: SB3Config) -> dict[str, Any]:
    from flipper_rl.integrations.sb3.extractor import FlipperFeaturesExtractor

    return {"features_extractor_class": FlipperFeaturesExtractor, "net_arch": list(cfg.net_arch),
            "features_extractor_kwargs": {"conv_filters": cfg.conv_filters, "vector_dim": cfg.vector_dim,
                                          # faster; PPO's orthogonal init needs the plain layout
                                          "channels_last": cfg.algo != "PPO"}}


def _model(cfg: SB3Config, env: gym.Env, out: Path):
    import stable_baselines3 as sb3

    cls = getattr(sb3, cfg.algo)
    policy_kwargs = _policy_kwargs(cfg)
    if (out / MODEL).is_file():
        # model.zip pickles policy_kwargs with the extractor class by module path; one saved before the
        # extractor moved (from flipper_rl.sb3) would not unpickle. The run's config rebuilds the same
        # kwargs, and SB3 takes custom_objects' entry instead of unpickling its own.
        model = cls.load(out / MODEL, env=env, device="cpu", custom_objects={"policy_kwargs": policy_kwargs})
        if cfg.algo != "PPO" and (out / REPLAY).is_file():
            model.load_replay_buffer(out / REPLAY)
        return model
    extra = {} if cfg.algo == "PPO" else {"buffer_size": cfg.buffer_size, "learning_starts": cfg.learning_starts}
    policy = "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) else "MlpPolicy"
    return cls(policy, env, seed=cfg.seed, policy_kwargs=policy_kwargs, device="cpu", verbose=0, **extra)


def saved_form(cfg: SB3Config) -> dict[str, Any]:
    """``cfg`` as ``sb3_config.json`` holds it (tuples as lists, and its ``kind``)."""
    return json.loads(json.dumps({"kind": "sb3", **asdict(cfg)}))


def resume_changes(saved: dict[str, Any], cfg: SB3Config) -> list[str]:
    """The fields in which ``cfg`` differs from a saved run's config beyond :data:`RESUME_MAY_CHANGE`
    (none: ``cfg`` may continue that run)."""
    config = saved_form(cfg)
    return sorted(k for k in {*saved, *config} if saved.get(k) != config.get(k) and k not in RESUME_MAY_CHANGE)


def _claim(cfg: SB3Config, out: Path, lock: RunDirLock) -> None:
    """Take ``out`` for ``cfg``'s run: a new one, the same run continued, or one that never saved a model
    started again (with ``cfg``, which may differ); anything else there is refused.

    Raises:
        RunDirError: ``out`` holds another kind of run, this kind with another config and a model,
            or another process is training it.
        StorageError: The OS refused a write.
    """
    config = saved_form(cfg)
    with writing(out, "run directory"):
        out.mkdir(parents=True, exist_ok=True)
    lock.acquire()
    held = check_run_dir(out, SB3_CONFIG)
    if not held:
        create_exclusive(out / SB3_CONFIG, json.dumps(config, indent=2).encode() + b"\n", "run config")
        return
    if SB3_MODEL in held:
        with writing(out / SB3_CONFIG, "run config"):
            saved = json.loads((out / SB3_CONFIG).read_text())
        diff = resume_changes(saved, cfg)
        if diff:
            raise RunDirError(f"{out} already holds an SB3 baseline run with another config ({', '.join(diff)} "
                              f"differ; only {', '.join(RESUME_MAY_CHANGE)} may change); pick a new directory")
    else:  # killed before its first model: nothing to continue, and its logs would mix with the new ones
        clear_run(out, keep=(SB3_CONFIG,))
    write_json(out / SB3_CONFIG, config)


def train_sb3(cfg: SB3Config, out: Path | str, progress: bool = False) -> dict[str, Any]:
    """Train (or continue) an SB3 baseline in ``out``; returns ``steps``, ``wall_s``, ``last_eval``.

    Raises:
        RunDirError: ``out`` holds another run (see :func:`~flipper_rl.training.rundir.check_run_dir`).
        StorageError: The OS refused a write (a full disk, ...), naming the file.
        ValueError: Env arguments the env refuses (before anything is written).
    """
    import torch

    out = Path(out)
    check_run_dir(out, SB3_CONFIG)  # refused before the envs are built; claimed once they are
    torch.set_num_threads(cfg.torch_threads)
    # Both envs first: env arguments either refuses are a refusal of the request, before any file is written.
    env = gym.make(cfg.env_id, **cfg.env_kwargs)
    eval_env = None
    try:
        eval_env = gym.make(cfg.env_id, **{**cfg.env_kwargs, **cfg.eval_env_kwargs})
        with RunDirLock(out) as lock:
            _claim(cfg, out, lock)
            return _learn(cfg, out, env, eval_env, progress)
    finally:
        env.close()
        if eval_env is not None:
            eval_env.close()


def _learn(cfg: SB3Config, out: Path, env: gym.Env, eval_env: gym.Env, progress: bool) -> dict[str, Any]:
    """The training of :func:`train_sb3` in its claimed directory: from its model, or from scratch."""
    from stable_baselines3.common.callbacks import BaseCallback

    from flipper_rl.control.evaluation import evaluate_env
    from flipper_rl.training.logger import RunLogger

    model = _model(cfg, env, out)
    state_path = out / SB3_STATE
    state = json.loads(state_path.read_text()) if state_path.is_file() else {"wall_s": 0.0, "last_eval": None}
    start_step = int(model.num_timesteps)
    logger = RunLogger(out, resume_step=start_step if start_step else None)
    t0 = time.monotonic()

    def evaluate_and_save(step: int) -> None:
        wall = state["wall_s"] + time.monotonic() - t0
        result, _ = evaluate_env(eval_env, SB3Controller(model), cfg.eval_episodes, cfg.eval_seed, progress=False)
        row = {"eval/return": result["mean_return"], "eval/length": result["mean_episode_steps"], "perf/wall_s": wall}
        for key, name in (("success_rate", "success_rate"), ("flip_rate", "flip_rate"), ("mean_sq_gyro", "sq_gyro")):
            if result[key] is not None:
                row[f"eval/{name}"] = result[key]
        logger.log(step, row)
        # beside the file, then moved over it: a kill or a full disk mid-save keeps the previous model
        with atomic_path(out / MODEL, "model", keep_suffix=True) as tmp:
            model.save(tmp)
        if cfg.algo != "PPO":
            with atomic_path(out / REPLAY, "replay buffer", keep_suffix=True) as tmp:
                model.save_replay_buffer(tmp)
        write_json(state_path, {"wall_s": wall, "last_eval": result, "step": step})

    class EveryN(BaseCallback):
        def _on_step(self) -> bool:
            if self.model.num_timesteps % cfg.eval_every == 0:
                evaluate_and_save(int(self.model.num_timesteps))
            return True

    try:
        if start_step < cfg.total_steps:
            model.learn(total_timesteps=cfg.total_steps - start_step, reset_num_timesteps=False, callback=EveryN(),
                        progress_bar=progress)
            if model.num_timesteps % cfg.eval_every:
                evaluate_and_save(int(model.num_timesteps))
    finally:
        logger.close()
    state = json.loads(state_path.read_text())
    return {"algo": f"sb3-{cfg.algo.lower()}", "steps": int(model.num_timesteps), "wall_s": round(state["wall_s"], 1),
            "last_eval": state["last_eval"], "model": SB3Controller(model)}


def sb3_config_from(data: dict[str, Any]) -> SB3Config:
    """An :class:`SB3Config` from a spec's or a saved ``sb3_config.json``'s fields (lists become tuples)."""
    data = {k: v for k, v in data.items() if k != "kind"}
    for key in ("conv_filters", "net_arch"):
        if isinstance(data.get(key), list):
            data[key] = tuple(data[key])
    unknown = sorted(set(data) - set(SB3Config.__dataclass_fields__))
    if unknown:
        raise ValueError(f"unknown SB3 baseline field(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(SB3Config.__dataclass_fields__)}")
    return SB3Config(**data)
