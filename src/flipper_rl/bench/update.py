"""Gradient-update speed of our DDPG / TD3 / SAC against Stable-Baselines3's on flipper-shaped data.

Both sides use the paper-architecture 2-D networks (same layers and sizes:
the SB3 features extractor *is* :class:`~flipper_rl.agents.networks.ObsEncoder`,
in SB3's usual NCHW layout) and a full 45000-transition replay of synthetic
uint8 depth frames (ours: frame-deduplicated uint8; SB3: ``DictReplayBuffer``
of uint8 boxes). The machine's speed drifts by +-20 % over seconds, so the two
runners alternate in blocks, their order rotates every repeat, and the ratio
is taken per repeat (median reported). SB3 is imported lazily (dev dependency).
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from flipper_rl.agents import gemm
from flipper_rl.agents.common import set_torch_threads
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.registry import algorithm
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.depth_codec import DEPTH_MAX_M, decode_depth

DEPTH_SHAPE = (4, 34, 34)


def flipper_space(dtype: type = np.float32) -> spaces.Dict:
    """The flipper env's observation space (depth in metres, or uint8 codes for SB3)."""
    high = DEPTH_MAX_M if dtype == np.float32 else 255
    depth = spaces.Box(0, high, DEPTH_SHAPE, dtype)
    imu = spaces.Box(-100.0, 100.0, (6,), np.float32)
    return spaces.Dict({"front_depth": depth, "back_depth": depth, "imu": imu})


def fill_replay(buffer: ReplayBuffer, n: int, rng: np.random.Generator,
                episode_len: int = 150) -> None:
    """Add ``n`` synthetic transitions with the env's frame-stacking semantics."""
    t_frames = DEPTH_SHAPE[0]
    stacks: dict[str, np.ndarray] = {}
    for i in range(n):
        if i % episode_len == 0:
            stacks = {k: np.repeat(_frame(rng), t_frames, 0) for k in ("front_depth", "back_depth")}
        obs = {**stacks, "imu": rng.normal(0, 3, 6).astype(np.float32)}
        stacks = {k: np.concatenate([v[1:], _frame(rng)]) for k, v in stacks.items()}
        nxt = {**stacks, "imu": rng.normal(0, 3, 6).astype(np.float32)}
        done = (i + 1) % episode_len == 0
        buffer.add(obs, rng.uniform(-1, 1, 2).astype(np.float32), float(rng.normal()), nxt,
                   False, done)


def _frame(rng: np.random.Generator) -> np.ndarray:
    return decode_depth(rng.integers(0, 256, (1, *DEPTH_SHAPE[1:]), dtype=np.uint8))


class _SpaceEnv(gym.Env):
    """Just the spaces SB3 needs to build its model; never stepped."""

    def __init__(self, observation_space: spaces.Space) -> None:
        self.observation_space = observation_space
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


SB3_NAMES = {"ddpg": "DDPG", "td3": "TD3", "sac": "SAC"}
"""Algorithms timed against SB3's class of the same name."""
TWIN_CRITICS = ("td3", "sac")


def _sb3_model(algo: str, cfg, buffer_size: int, batch_size: int, rng: np.random.Generator):
    import stable_baselines3  # dev dependency: imported only here
    from stable_baselines3.common.logger import Logger

    from flipper_rl.integrations.sb3.extractor import FlipperFeaturesExtractor

    # the same encoder as ours, in SB3's usual NCHW layout
    kwargs = dict(features_extractor_class=FlipperFeaturesExtractor,
                  features_extractor_kwargs={"channels_last": False, **cfg.network.to_json()},
                  net_arch=list(cfg.network.hidden),
                  activation_fn=torch.nn.LeakyReLU, share_features_extractor=False)
    model = getattr(stable_baselines3, SB3_NAMES[algo])("MultiInputPolicy", _SpaceEnv(flipper_space(np.uint8)),
                    buffer_size=buffer_size, batch_size=batch_size, learning_starts=0,
                    learning_rate=cfg.critic_lr, tau=cfg.tau, gamma=cfg.gamma,
                    policy_kwargs=kwargs, device="cpu", seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    rb = model.replay_buffer
    for store in (rb.observations, rb.next_observations):
        for arr in store.values():
            if arr.dtype == np.uint8:
                arr[:] = rng.integers(0, 256, arr.shape, dtype=np.uint8)
            else:
                arr[:] = rng.normal(0, 3, arr.shape)
    rb.actions[:] = rng.uniform(-1, 1, rb.actions.shape)
    rb.rewards[:] = rng.normal(0, 1, rb.rewards.shape)
    rb.full, rb.pos = True, 0
    return model


def bench_update(repeats: int = 12, block_updates: int = 15, warmup_updates: int = 10,
                 batch_size: int = 64, buffer_size: int = 45000, threads: int = 0,
                 amp_bf16: bool = False, include_sb3: bool = True, seed: int = 0, algo: str = "ddpg",
                 shared_twin_encoder: bool = True) -> dict[str, Any]:
    """Measure gradient updates per second (ours and SB3's, interleaved).

    Args:
        algo: ``ddpg``, ``td3`` or ``sac`` (each against SB3's own, with the same networks and
            its default settings; TD3's delayed actor makes half its steps critic-only on both sides).
        repeats: Rounds of one block per runner (order rotated each round).
        block_updates: Updates per timed block.
        warmup_updates: Untimed updates per runner first (oneDNN set-up).
        batch_size: Minibatch size.
        buffer_size: Transitions in each replay (45000 as in the paper).
        threads: Torch threads (0: torch's default).
        amp_bf16: Time our update under bfloat16 autocast.
        include_sb3: Also time SB3 (needs stable-baselines3).
        seed: Seed of the synthetic data and networks.
        shared_twin_encoder: TD3 / SAC: our two critics share one encoder (``twin_shared_encoder``),
            which is SB3's layout (its ``ContinuousCritic`` has one features extractor for all its
            Q networks), so both sides run the same networks. False: ours has one encoder per
            critic (the TD3 paper's layout, twice SB3's critic encoder work).

    Returns:
        ``updates_per_s``, ``sb3_updates_per_s``, ``ratio`` (medians; the ratio
        of per-repeat ratios), ``ratios``; ``cpu_ms_per_update``, ``sb3_cpu_ms_per_update``, ``cpu_ratio``,
        ``cpu_ratios``: the same by the process's CPU time (a steadier figure where other jobs share the
        cores: time spent descheduled does not count; with several threads, their spin-waits do);
        ``update_gemm`` (the kernel of our wide layers, :mod:`flipper_rl.agents.gemm`), ``replay_bytes_per_transition``,
        ``replay_mb_45000`` (MB = 1e6 bytes), ``params_actor``, ``params_critic``,
        ``threads``, ``batch_size``, ``amp_bf16``.
    """
    threads = set_torch_threads(threads)
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    if algo not in SB3_NAMES:
        raise ValueError(f"algo={algo!r}; allowed: {', '.join(SB3_NAMES)}")
    config_cls, agent_cls = algorithm(algo)
    names = {f.name for f in dataclasses.fields(config_cls)}
    if amp_bf16 and "amp_bf16" not in names:
        raise ValueError(f"--bf16: {algo} has no bfloat16 autocast (only ddpg)")
    extra = {"amp_bf16": amp_bf16} if amp_bf16 else {}
    if algo in TWIN_CRITICS:
        extra["network"] = NetConfig(twin_shared_encoder=shared_twin_encoder)
    cfg = config_cls(batch_size=batch_size, buffer_size=buffer_size, **extra)
    spec = ObsSpec.from_space(flipper_space())
    agent = agent_cls(cfg, spec, spaces.Box(-1.0, 1.0, (2,), np.float32), np.random.SeedSequence(seed))
    buffer = agent.buffer
    fill_replay(buffer, buffer_size, rng)

    def ours(n: int) -> None:
        for _ in range(n):
            stats = agent.gradient_step(buffer.sample(batch_size))
            for v in stats.values():  # the trainer reads the losses each update, as SB3 does
                float(v)

    runners = {"ours": ours}
    if include_sb3:
        model = _sb3_model(algo, cfg, buffer_size, batch_size, rng)
        runners["sb3"] = lambda n: model.train(gradient_steps=n, batch_size=batch_size)
    for run in runners.values():
        run(warmup_updates)
    rates: dict[str, list[float]] = {k: [] for k in runners}
    cpu_ms: dict[str, list[float]] = {k: [] for k in runners}  # process CPU time per update
    names = list(runners)
    for r in range(repeats):
        for name in names[r % len(names):] + names[: r % len(names)]:
            t0, c0 = time.perf_counter(), time.process_time()
            runners[name](block_updates)
            rates[name].append(block_updates / (time.perf_counter() - t0))
            cpu_ms[name].append((time.process_time() - c0) * 1e3 / block_updates)
    out: dict[str, Any] = {"updates_per_s": statistics.median(rates["ours"]),
                           "cpu_ms_per_update": round(statistics.median(cpu_ms["ours"]), 2)}
    if include_sb3:
        ratios = [a / b for a, b in zip(rates["ours"], rates["sb3"], strict=True)]
        cpu_ratios = [b / a for a, b in zip(cpu_ms["ours"], cpu_ms["sb3"], strict=True)]
        out.update(sb3_updates_per_s=statistics.median(rates["sb3"]),
                   ratio=statistics.median(ratios), ratios=[round(x, 3) for x in ratios],
                   sb3_cpu_ms_per_update=round(statistics.median(cpu_ms["sb3"]), 2),
                   cpu_ratio=statistics.median(cpu_ratios), cpu_ratios=[round(x, 3) for x in cpu_ratios])
    bpt = buffer.bytes_per_transition
    out.update(replay_bytes_per_transition=round(bpt, 1), replay_mb_45000=round(bpt * 45000 / 1e6, 1),
               params_actor=sum(p.numel() for p in agent.actor.parameters()),
               params_critic=sum(p.numel() for p in agent.critic.parameters()),
               threads=threads, batch_size=batch_size, amp_bf16=amp_bf16,
               update_gemm="onednn" if gemm.USE_ONEDNN else "blas",
               twin_shared_encoder=shared_twin_encoder if algo in TWIN_CRITICS else None)
    return out
