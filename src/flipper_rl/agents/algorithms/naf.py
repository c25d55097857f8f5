"""NAF: normalized advantage functions (Gu, Lillicrap, Sutskever & Levine 2016), the paper's "continuous DQN".

Q-learning with continuous actions by making Q quadratic in the action, so its maximum is known:

    Q(s, a) = V(s) - 1/2 (a - mu(s))^T P(s) (a - mu(s)),   P(s) = L(s) L(s)^T,

with L lower-triangular and a positive (exponentiated) diagonal, so P is positive definite and
argmax_a Q(s, a) = mu(s). Here mu is an :class:`~flipper_rl.agents.networks.Actor` (its own
encoder; it is the deployed policy, as DDPG's actor) and V, L come from one head network with
another encoder; both learn from the one TD loss through the quadratic. Read top to bottom: the
config; the agent (mu, the V/L head, a target copy of V, one Adam, replay, Gaussian
exploration). Each gradient step:

1. target: y = r + gamma (1 - terminated) V'(s') (V' is the target value head: max_a Q' = V');
2. loss: (Q(s, a) - y)^2 into mu, V and L;
3. V' <- tau V + (1 - tau) V'.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import check_batch_fits, make_adam, make_target, soft_update, td_target
from flipper_rl.agents.heads import UpdateSchedule, run_updates
from flipper_rl.agents.networks import NetConfig, build_actor, build_encoder, input_memory_format, mlp
from flipper_rl.agents.noise import GaussianNoise
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, action_bounds
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.validation import bounds, validate_fields


@dataclass
class NAFConfig:
    """NAF's own settings (the run's env and loop parts live in the run config)."""

    network: NetConfig = field(default_factory=NetConfig)
    """Architecture of mu (an actor) and of the V / L head network (each has its own encoder)."""
    lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))
    """Adam learning rate of mu and the head together."""
    tau: float = field(default=5e-3, metadata=bounds(gt=0, le=1))
    """Target value head soft-update rate."""
    gamma: float = field(default=0.99, metadata=bounds(ge=0, le=1))
    """Discount factor."""
    batch_size: int = field(default=64, metadata=bounds(ge=1, le=65_536))
    """Minibatch size of each gradient update."""
    buffer_size: int = field(default=45000, metadata=bounds(ge=1, le=2_000_000))
    """Replay capacity in transitions."""
    learning_starts: int = field(default=1000, metadata=bounds(ge=0, le=1_000_000_000))
    """Env steps before the first gradient update."""
    updates_per_step: float = field(default=1.0, metadata=bounds(ge=0, le=64))
    """Gradient updates per env step."""
    random_warmup: bool = True
    """Uniform random actions until ``learning_starts``."""
    exploration_std: float = field(default=0.2, metadata=bounds(ge=0, le=10))
    """Std of the Gaussian noise added to mu(s) when acting."""
    max_grad_norm: float = field(default=10.0, metadata=bounds(gt=0, le=1e6))
    """Gradient norm clip of each update."""

    def __post_init__(self) -> None:
        validate_fields(self)  # a network that is not a NetConfig is refused here, by name
        check_batch_fits(self)


class ValueHead(nn.Module):
    """V(s) and the lower-triangular factor L(s) of the advantage's precision matrix."""

    def __init__(self, spec: ObsSpec, action_dim: int, cfg: NetConfig) -> None:
        super().__init__()
        self.encoder = build_encoder(spec.without(PRIVILEGED_KEY), cfg)
        self.trunk = mlp(self.encoder.features_dim, cfg.hidden, cfg.leaky_slope)
        self.value = nn.Linear(cfg.hidden[-1], 1)
        self.rows, self.cols = torch.tril_indices(action_dim, action_dim)
        self.factor = nn.Linear(cfg.hidden[-1], len(self.rows))
        self.action_dim = action_dim

    def forward(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, 1)`` values and ``(B, d, d)`` lower-triangular L with a positive diagonal."""
        h = self.trunk(self.encoder(obs))
        entries = self.factor(h)
        diagonal = self.rows == self.cols
        entries = torch.where(diagonal, entries.clamp(-10.0, 5.0).exp(), entries)
        L = h.new_zeros(h.shape[0], self.action_dim, self.action_dim)
        L[:, self.rows, self.cols] = entries
        return self.value(h), L


def naf_q(value: torch.Tensor, L: torch.Tensor, mu: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """Q = V - 1/2 (a - mu)^T L L^T (a - mu), ``(B, 1)``."""
    u = torch.bmm(L.transpose(1, 2), (action - mu).unsqueeze(2))  # L^T (a - mu)
    return value - 0.5 * (u * u).sum(dim=(1, 2)).unsqueeze(1)


class NAF:
    """NAF agent (implements :class:`~flipper_rl.agents.protocol.Agent`).

    Args:
        config: NAF settings.
        spec: Observation layout.
        action_space: The env's 1-D finite Box; the agent acts in [-1, 1] per component.
        seeds: Seed sequence of the agent's draws (replay, exploration, warm-up).
        env_id: Gymnasium id of the training env (recorded in the policy).
        device: Torch device.
    """

    ends_itself = False

    def __init__(self, config: NAFConfig, spec: ObsSpec, action_space: spaces.Box,
                 seeds: np.random.SeedSequence, env_id: str = "", device: str = "cpu") -> None:
        self.low, self.high = action_bounds(action_space)
        self.action_dim = len(self.low)
        self.spec, self.cfg, self.env_id = spec, config, env_id
        self.device = torch.device(device)
        self.actor = build_actor(spec, self.action_dim, config.network).to(self.device)
        self.head = ValueHead(spec, self.action_dim, config.network).to(self.device)
        self.head_target = make_target(self.head)
        self.optimizer = make_adam([*self.actor.parameters(), *self.head.parameters()], config.lr)
        replay_ss, noise_ss, warmup_ss = seeds.spawn(3)
        self.buffer = ReplayBuffer(spec, self.action_dim, config.buffer_size,
                                   seed=int(replay_ss.generate_state(1)[0]),
                                   memory_format=input_memory_format(config.network.net), device=self.device)
        self.noise = GaussianNoise(self.action_dim, np.random.default_rng(noise_ss), sigma=config.exploration_std)
        self.rng = np.random.default_rng(warmup_ss)
        self.schedule = UpdateSchedule(config.updates_per_step)
        self.steps, self.n_updates = 0, 0
        self.finished, self.milestone = False, False

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        self.noise.reset()
        return None

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        """Uniform random during warm-up, else mu(s) + Gaussian noise, clipped to [-1, 1]."""
        if self.cfg.random_warmup and self.steps < self.cfg.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)
        with torch.inference_mode():
            mu = self.actor(obs_to_tensors(self.spec, obs, self.device)).float().cpu().numpy()[0]
        return np.clip(mu + self.noise.sample(), -1.0, 1.0).astype(np.float32)

    def observe(self, t: Transition) -> None:
        self.buffer.add(t.obs, t.action, float(t.reward), t.next_obs, t.terminated, t.truncated,
                        t.env_index, t.first)
        self.steps += 1

    def update(self) -> dict[str, float]:
        if self.steps < self.cfg.learning_starts or len(self.buffer) < self.cfg.batch_size:
            return {}
        return run_updates(self.gradient_step, self.buffer, self.cfg.batch_size, self.schedule.due())

    def policy(self) -> Policy:
        return Policy(self.actor, self.spec, self.low, self.high, self.cfg.network, "naf", self.env_id,
                      device=self.device)

    # --- the algorithm ----------------------------------------------------------------------
    def q_values(self, obs: dict[str, torch.Tensor], action: torch.Tensor) -> torch.Tensor:
        """Q(s, a) of the quadratic model."""
        value, L = self.head(obs)
        return naf_q(value, L, self.actor(obs), action)

    def gradient_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One NAF gradient step on ``batch``; returns detached scalar diagnostics."""
        with torch.no_grad():
            next_value, _ = self.head_target(batch.next_obs)  # max_a Q'(s', a) = V'(s')
        y = td_target(batch.rewards, batch.terminated, next_value, self.cfg.gamma)
        q = self.q_values(batch.obs, batch.actions)
        loss = F.mse_loss(q, y)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_([*self.actor.parameters(), *self.head.parameters()], self.cfg.max_grad_norm)
        self.optimizer.step()
        soft_update(self.head_target, self.head, self.cfg.tau)
        self.n_updates += 1
        return {"critic_loss": loss.detach(), "q_mean": q.detach().mean()}

    # --- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"actor": self.actor.state_dict(), "head": self.head.state_dict(),
                "head_target": self.head_target.state_dict(), "optimizer": self.optimizer.state_dict(),
                "replay": self.buffer.state_dict(), "noise": self.noise.state_dict(),
                "rng": self.rng.bit_generator.state, "steps": self.steps, "n_updates": self.n_updates,
                "update_credit": self.schedule.credit}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name in ("actor", "head", "head_target"):
            getattr(self, name).load_state_dict(state[name])
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))
        self.buffer.load_state_dict(state["replay"])
        self.noise.load_state_dict(state["noise"])
        self.rng.bit_generator.state = state["rng"]
        self.steps, self.n_updates = int(state["steps"]), int(state["n_updates"])
        self.schedule.credit = float(state["update_credit"])
