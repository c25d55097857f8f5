"""Algorithms by name, and the named presets of the command line.

Adding an algorithm: write ``flipper_rl/agents/NAME.py`` with a config
dataclass and an agent class (see :mod:`flipper_rl.agents.protocol`), then add
one line to :data:`ALGORITHMS`. Modules are imported only when used, so the
command line stays fast and no algorithm depends on another.
"""

from __future__ import annotations

import importlib
from typing import Any

ALGORITHMS: dict[str, tuple[str, str, str]] = {
    "ddpg": ("flipper_rl.agents.algorithms.ddpg", "DDPGConfig", "DDPG"),
    "dagger": ("flipper_rl.agents.algorithms.dagger", "DAggerConfig", "DAgger"),
    "td3": ("flipper_rl.agents.algorithms.td3", "TD3Config", "TD3"),
    "sac": ("flipper_rl.agents.algorithms.sac", "SACConfig", "SAC"),
    "dqn": ("flipper_rl.agents.algorithms.dqn", "DQNConfig", "DQN"),
    "naf": ("flipper_rl.agents.algorithms.naf", "NAFConfig", "NAF"),
    "rsac": ("flipper_rl.agents.algorithms.rsac", "RSACConfig", "RSAC"),
}
"""name -> (module, config class, agent class)."""

# RL fine-tuning past the teacher: TD3+BC from the DAgger controller (the actor starts as it and
# stays near it), a cheap asymmetric critic on the privileged state, a critic warm-up, small
# exploration noise, the paper's reward with the gyro term weighted up (at the paper's weight
# 1 it is ~0.3 % of an episode's return: no gradient towards smoothness would survive Q's noise).
# A small actor learning rate: with actor_lr 3e-4 and bc_alpha 1, ten actor steps (Adam moves every
# weight by ~lr per step, whatever the BC term says) took `standard` success from 1.00 to 0.00.
_FINETUNE: dict[str, Any] = dict(
    env_kwargs={"terrain": "train", "proprioception": True, "privileged": True, "gyro_weight": [20.0, 20.0, 20.0]},
    eval_env_kwargs={"terrain": "standard"}, reward="paper", init_policy="pretrained-dagger",
    bc_alpha=0.2, actor_lr=1e-5, actor_delay_updates=2000, asymmetric_critic=True, critic_depth=False,
    vector_dim=32, hidden=(256, 256), exploration_std=0.05, random_warmup=False,
    batch_size=64, buffer_size=100_000, learning_starts=1000, updates_per_step=0.5,
    total_steps=30_000, eval_every=5000, eval_episodes=10, checkpoint_every=None,
    checkpoint_every_s=600, log_every=500, num_envs=1, torch_threads=1)
"""The ``finetune`` preset's fields (``finetune-qf`` changes a few)."""

_SCRATCH: dict[str, Any] = dict(
    env_kwargs={"terrain": "train", "proprioception": True, "privileged": True},
    eval_env_kwargs={"terrain": "standard"}, reward="shaped", asymmetric_critic=True,
    critic_depth=False, conv_filters=(8, 16), vector_dim=32, hidden=(128, 128),
    batch_size=64, buffer_size=100_000, learning_starts=2000, total_steps=400_000,
    eval_every=5000, eval_episodes=5, checkpoint_every=None, checkpoint_every_s=600,
    log_every=500, num_envs=2, torch_threads=1)
"""The ``scratch`` preset's fields (``scratch-fast`` changes three)."""

PRESETS: dict[str, tuple[str, dict[str, Any]]] = {
    # The paper's learning setup (section "Learning Setup"); what it leaves open
    # (batch, gamma, OU parameters) uses the DDPG paper's values.
    "paper": ("ddpg", dict(actor_lr=1e-6, critic_lr=1e-6, tau=1e-5, buffer_size=45000, noise="ou",
                           noise_sigma=0.2, noise_theta=0.15, noise_dt=1.0, max_episode_steps=150,
                           reward="paper", batch_size=64, learning_starts=64, random_warmup=False)),
    # Values that learn in reasonable CPU time (Pendulum-v1 in ~1 minute).
    "fast": ("ddpg", dict(actor_lr=1e-4, critic_lr=1e-3, tau=5e-3, buffer_size=45000, noise="ou",
                          noise_sigma=0.2, noise_theta=0.15, noise_dt=1.0, reward="paper",
                          batch_size=64, learning_starts=1000, random_warmup=True)),
    # DAgger from the scripted expert (the shipped climber): 12 rounds of 24 episodes on the
    # train half of the random flights (a quarter on `standard`), evaluated on `standard`.
    "climb": ("dagger", dict(env_kwargs={"terrain": "train", "proprioception": True},
                             eval_env_kwargs={"terrain": "standard"}, total_steps=None, eval_every=None,
                             checkpoint_every=None, eval_episodes=10, eval_seed=10_000_000, torch_threads=1)),
    # The same DAgger on every terrain kind (flights up and down, curbs, ramps, mixed courses):
    # the train half of each, a share on `standard` so that the ascent stays as good, evaluated
    # on the mixed course. Longer: more rounds and episodes, and episodes up to 400 steps.
    "climb-multi": ("dagger", dict(env_id="flipper_rl/FlipperTerrain-v0",
                                   env_kwargs={"terrain": "multi-train", "proprioception": True},
                                   eval_env_kwargs={"terrain": "mixed"}, total_steps=None, eval_every=None,
                                   checkpoint_every=None, eval_episodes=5, eval_seed=10_000_000, torch_threads=1,
                                   iterations=16, episodes_per_iteration=30, standard_fraction=0.15,
                                   capacity=400_000)),
    "finetune": ("td3", _FINETUNE),
    # The same fine-tuning with the Q-filter on its BC term (Nair et al. 2018: imitate the teacher only
    # where the critic still prefers its action, so the actor may leave it where the critic found
    # better), twice the exploration noise (the smoother ride at the top of a flight needs the front
    # flippers down several steps earlier than the teacher puts them: docs/results.md), and its
    # in-run evaluations on flights of the training distribution (20 episodes every 2,500 steps),
    # not on `standard` alone, whose one 6-step flight never shows the short steep flights where the
    # teacher's copy swings most.
    "finetune-qf": ("td3", {**_FINETUNE, "bc_q_filter": True, "exploration_std": 0.1,
                            "eval_env_kwargs": {"terrain": "train"}, "eval_every": 2500, "eval_episodes": 20}),
    # RL from scratch on the stairs (no demonstrations, no scripted controller): SAC with an
    # asymmetric, camera-free critic on the privileged state, a light actor encoder sized for
    # 34x34 depth on a CPU, two envs stepping while it learns, the shaped reward (paper + height).
    "scratch": ("sac", _SCRATCH),
    # `scratch` with 3-step returns, one env and a 20k-step budget: the ablation's strongest single
    # change (docs/results.md, "Ablation"); every seed of four reached the from-scratch target at 20k
    # env steps (docs/results.md, "3-step returns"). `scratch` stays as it was so that its reported
    # runs keep their recipe.
    "scratch-fast": ("sac", dict(_SCRATCH, n_step=3, num_envs=1, total_steps=20_000)),
    # The recurrent counterpart of `scratch`: recurrent SAC, whose actor sees one depth frame per camera per
    # step and keeps an LSTM memory, with the same camera-free asymmetric critic; one env (the memory
    # belongs to the episode in progress). Benchmarked in docs/benchmark.md (`rsac-lstm`).
    "recurrent": ("rsac", dict(env_kwargs={"terrain": "train", "proprioception": True, "privileged": True},
                               eval_env_kwargs={"terrain": "standard"}, reward="shaped", critic_depth=False,
                               conv_filters=(8, 16), vector_dim=32, hidden=(128, 128), buffer_size=100_000,
                               learning_starts=2000, total_steps=400_000, eval_every=5000, eval_episodes=5,
                               checkpoint_every=None, checkpoint_every_s=600, log_every=500, num_envs=1,
                               torch_threads=1)),
}
"""name -> (algorithm, field overrides by field name); applied on the algorithm's defaults."""


def algorithm(name: str) -> tuple[type, type]:
    """(config class, agent class) of a registered algorithm.

    Raises:
        ValueError: Unknown name, listing the known ones.
    """
    if name not in ALGORITHMS:
        raise ValueError(f"algo={name!r} is not known; allowed: {', '.join(ALGORITHMS)}")
    module, config_cls, agent_cls = ALGORITHMS[name]
    mod = importlib.import_module(module)
    return getattr(mod, config_cls), getattr(mod, agent_cls)
