"""Building blocks the twin-critic agents (TD3, SAC) share, on top of :mod:`~flipper_rl.agents.networks`.

* :class:`TwinCritic`: two independent Q(s, a) critics (each with its own encoder)
  held as one module, so one target copy, one Adam and one soft update cover both;
* :class:`SquashedGaussianActor`: SAC's stochastic policy a = tanh(mu(s) + sigma(s) eps).
  Its mean path *is* an :class:`~flipper_rl.agents.networks.Actor` (``mean_actor``), so the
  deterministic action tanh(mu(s)) deploys as an ordinary actor policy and loads with
  :func:`flipper_rl.agents.policies.actor.load_policy` unchanged;
* :class:`Temperature`: SAC's tuned entropy temperature alpha = exp(log_alpha);
* :class:`UpdateSchedule` and :func:`run_updates`: the update-to-data ratio (fractional ratios
  carry their credit over env steps) and the averaging of per-step metrics.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn

from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import make_adam
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import Actor, build_actor, build_critic
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.replay import ReplayBuffer

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
"""Range of the Gaussian's log standard deviation (pre-tanh units), as in CleanRL's SAC."""

_LOG_2PI = math.log(2.0 * math.pi)
_LOG_2 = math.log(2.0)


class TwinCritic(nn.Module):
    """Q1(s, a) and Q2(s, a): two critics (:class:`~flipper_rl.agents.networks.Critic`).

    Each has its own encoder, or with ``cfg.twin_shared_encoder`` both use Q1's (one module, so
    its weights are one parameter set that both losses train, and each batch is encoded once).
    Held as one module so one target copy, one Adam and one soft update cover both.

    Args:
        spec: Observation layout.
        action_dim: Number of action components.
        cfg: Architecture of both critics.
        privileged: Both also see the privileged state (asymmetric critics; see ``build_critic``).
    """

    def __init__(self, spec: ObsSpec, action_dim: int, cfg: NetConfig, privileged: bool = False) -> None:
        super().__init__()
        self.shared = cfg.twin_shared_encoder
        self.q1 = build_critic(spec, action_dim, cfg, privileged)
        self.q2 = build_critic(spec, action_dim, cfg, privileged)
        if self.shared:
            self.q2.encoder = self.q1.encoder

    def forward(self, obs: dict[str, torch.Tensor], action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(Q1, Q2)``, each ``(B, 1)``."""
        if self.shared:
            features = self.q1.encoder(obs)
            return self.q1.from_features(features, action), self.q2.from_features(features, action)
        return self.q1(obs, action), self.q2(obs, action)

    def min_q(self, obs: dict[str, torch.Tensor], action: torch.Tensor) -> torch.Tensor:
        """Clipped double-Q estimate min(Q1, Q2), ``(B, 1)``: the overestimation-resistant value."""
        q1, q2 = self(obs, action)
        return torch.minimum(q1, q2)

    def td_loss(self, obs: dict[str, torch.Tensor], action: torch.Tensor,
                y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Both critics' squared error to the one target, (Q1 - y)^2 + (Q2 - y)^2 averaged, and Q1."""
        q1, q2 = self(obs, action)
        return F.mse_loss(q1, y) + F.mse_loss(q2, y), q1


class SquashedGaussianActor(nn.Module):
    """Tanh-squashed Gaussian policy with a state-dependent standard deviation.

    u ~ N(mu(s), sigma(s)^2), a = tanh(u) in (-1, 1). ``mean_actor`` is a plain
    :class:`~flipper_rl.agents.networks.Actor` whose ``out`` layer gives mu(s), so
    ``mean_actor(obs) = tanh(mu(s))`` is the deterministic (deployed) action; ``log_std``
    reads the same trunk features.

    Args:
        spec: Observation layout.
        action_dim: Number of action components.
        cfg: Architecture (encoder and trunk as every actor's).
    """

    def __init__(self, spec: ObsSpec, action_dim: int, cfg: NetConfig) -> None:
        super().__init__()
        self.mean_actor: Actor = build_actor(spec, action_dim, cfg)
        self.log_std = nn.Linear(cfg.hidden[-1], action_dim)
        # small like the mean head: the initial sigma is the middle of the range, for every state
        nn.init.uniform_(self.log_std.weight, -3e-3, 3e-3)
        nn.init.uniform_(self.log_std.bias, -3e-3, 3e-3)

    def distribution(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Pre-tanh mean and log standard deviation, each ``(B, action_dim)``."""
        m = self.mean_actor
        features = m.trunk(m.encoder(obs))
        # a scaled tanh bounds log sigma to [LOG_STD_MIN, LOG_STD_MAX] without a hard clamp's dead gradient
        log_std = torch.tanh(self.log_std(features))
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (log_std + 1.0)
        return m.out(features), log_std

    def sample(self, obs: dict[str, torch.Tensor],
               generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised sample and its log density.

        Args:
            obs: Observation batch.
            generator: Source of the Gaussian draws (the agent's own, for reproducibility).

        Returns:
            ``(action, log_prob)``: ``(B, action_dim)`` in (-1, 1) (differentiable in the
            network's weights) and ``(B, 1)`` log pi(a|s) including the tanh correction.
        """
        mean, log_std = self.distribution(obs)
        eps = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
        u = mean + log_std.exp() * eps
        gauss = -0.5 * eps.square() - log_std - 0.5 * _LOG_2PI
        # log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)): exact, and finite where tanh(u) rounds to 1
        squash = 2.0 * (_LOG_2 - u - F.softplus(-2.0 * u))
        return torch.tanh(u), (gauss - squash).sum(dim=1, keepdim=True)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Deterministic action tanh(mu(s)), ``(B, action_dim)``."""
        return self.mean_actor(obs)


class Temperature:
    """SAC's entropy temperature alpha = exp(log_alpha), tuned (``autotune``) so that the policy's
    entropy tracks ``target_entropy`` = -action_dim: alpha falls while the entropy is above the
    target and rises below it. log alpha (not alpha) is the variable, so its step size does not
    shrink with alpha.

    Args:
        action_dim: Action components (the target entropy is minus this).
        initial_alpha: alpha at the start (all along without ``autotune``).
        lr: Adam learning rate of log alpha.
        autotune: Tune alpha (False: it stays fixed, and :meth:`step` does nothing).
        device: Torch device of log alpha.
    """

    def __init__(self, action_dim: int, initial_alpha: float, lr: float, autotune: bool,
                 device: torch.device) -> None:
        self.target_entropy = -float(action_dim)
        self.log_alpha = torch.full((1,), math.log(initial_alpha), device=device, requires_grad=autotune)
        self.opt = make_adam([self.log_alpha], lr) if autotune else None

    @property
    def alpha(self) -> torch.Tensor:
        """alpha as a ``(1,)`` tensor without gradient."""
        return self.log_alpha.detach().exp()

    def step(self, logp: torch.Tensor, mean: Callable[[torch.Tensor], torch.Tensor] = torch.mean) -> dict:
        """One step on -log_alpha (log pi(a~|s) + target_entropy), averaged by ``mean``; its loss as a
        metric (nothing without ``autotune``)."""
        if self.opt is None:
            return {}
        loss = -mean(self.log_alpha * (logp.detach() + self.target_entropy))
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return {"alpha_loss": loss.detach()}


class UpdateSchedule:
    """How many gradient steps are due after each env step, at ``per_step`` updates per env step.

    A fractional ratio carries its remainder over (0.5 = one update every second step).

    Args:
        per_step: Update-to-data ratio.
    """

    def __init__(self, per_step: float) -> None:
        self.per_step, self.credit = per_step, 0.0

    def due(self) -> int:
        """Gradient steps to run now (the credit keeps what is left)."""
        self.credit += self.per_step
        n = int(self.credit)
        self.credit -= n
        return n


def run_updates(gradient_step: Callable[[Batch], dict[str, torch.Tensor]], buffer: ReplayBuffer,
                batch_size: int, n: int) -> dict[str, float]:
    """Run ``n`` gradient steps on fresh minibatches; each metric averaged over the steps that report it.

    Delayed updates (TD3's actor) report their metrics only on some steps, so the mean of each
    key is over its own count. ``updates`` (the number of steps) is added when ``n > 0``.
    """
    sums: dict[str, float] = {}
    counts: dict[str, int] = {}
    for _ in range(n):
        for k, v in gradient_step(buffer.sample(batch_size)).items():
            sums[k] = sums.get(k, 0.0) + float(v)
            counts[k] = counts.get(k, 0) + 1
    return {k: v / counts[k] for k, v in sums.items()} | ({"updates": float(n)} if n else {})
