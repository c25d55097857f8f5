"""Actor and critic networks of Paolo, Tai & Liu (2017), sized for 34x34 depth on CPU.

Layout (both networks): one convolutional branch per depth camera with
*linear* activations (the paper's choice: no nonlinearity inside the conv
branches), one dense branch (LeakyReLU) per vector input (IMU, optional
proprioception) and, in the critic only, a dense branch for the action; the
branch outputs are concatenated and go through three dense LeakyReLU layers
and an output layer (tanh for the actor, linear for the critic).

Default sizes (chosen to train fast on a 2-core CPU; the paper gives none):

* conv branch ``net="2d"``: the 4 frames are input channels.
  Conv2d(4->16, k4, s2): 34x34 -> 16x16; Conv2d(16->32, k3, s2): -> 7x7;
  1568 features per camera.
* conv branch ``net="3d"``: the time axis stays intact until the dense layers
  (temporal kernel 1). Conv3d(1->16, k(1,4,4), s(1,2,2)): 4x16x16;
  Conv3d(16->32, k(1,3,3), s(1,2,2)): 4x7x7; 6272 features per camera.
* vector / action branches: Linear(d->64) + LeakyReLU.
* trunk: 256 -> 256 -> 128 (LeakyReLU, slope 0.01), then the output layer,
  initialised uniform(+-3e-3) as in Lillicrap et al. so initial Q and actions are ~0.
  Parameters (flipper observations): actor 0.93 M, critic 0.95 M.

The critic's first trunk layer acts on concat(obs features, action features)
but is stored as two matrices (same function, same init) so the actor-loss
backward skips the observation side. Conv features are flattened in
channels-last order (a free view; the dense layer absorbs the permutation).

The observation :class:`~flipper_rl.agents.encoder.ObsEncoder` is separate from the heads (as SB3's
features extractors), so TD3 / recurrent / discrete agents reuse it, and it
works for plain Box observations (dense branch only, e.g. Pendulum-v1).
Conv inputs and weights are channels_last: oneDNN's conv backward is 2-3x
slower in NCHW on this CPU (measured in the project's simulation findings).
The first dense layer on the conv features (the actor's first trunk layer, the
critic's ``obs_in``) is a :class:`WideLinear`: inside a gradient update it may
multiply with oneDNN instead of MKL (:mod:`flipper_rl.agents.gemm`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from flipper_rl.agents.encoder import ObsEncoder, build_encoder, dense_branch
from flipper_rl.agents.gemm import wide_linear
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec
from flipper_rl.sim.privileged_fields import privileged_keep


class WideLinear(nn.Linear):
    """An ``nn.Linear`` on the conv features (the widest layer of a network): inside a gradient update
    it may multiply with oneDNN (:mod:`flipper_rl.agents.gemm`); the same parameters, initialisation
    and state dict as ``nn.Linear``, and ``F.linear`` everywhere else."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return wide_linear(x, self.weight, self.bias)


def mlp(in_dim: int, hidden: Sequence[int], slope: float, first: type[nn.Linear] = nn.Linear) -> nn.Sequential:
    """Dense LeakyReLU trunk; its output width is ``hidden[-1]``; ``first`` is the first layer's class."""
    layers: list[nn.Module] = []
    for i, width in enumerate(hidden):
        layers += [(first if i == 0 else nn.Linear)(in_dim, width), nn.LeakyReLU(slope)]
        in_dim = width
    return nn.Sequential(*layers)


def _small_init(layer: nn.Linear, bound: float = 3e-3) -> nn.Linear:
    nn.init.uniform_(layer.weight, -bound, bound)
    nn.init.uniform_(layer.bias, -bound, bound)
    return layer


def _concat_init(*parts: nn.Linear) -> None:
    """Initialise split layers as one nn.Linear over the concatenated input would be."""
    fan_in = sum(p.in_features for p in parts)
    bound = 1.0 / fan_in**0.5
    for p in parts:
        nn.init.uniform_(p.weight, -bound, bound)  # == kaiming_uniform(a=sqrt(5)) of nn.Linear
        if p.bias is not None:
            nn.init.uniform_(p.bias, -bound, bound)


class Actor(nn.Module):
    """Deterministic policy mu(s) in [-1, 1]^action_dim.

    Args:
        encoder: Observation encoder (owned by this actor; not shared with the critic).
        action_dim: Number of action components.
        hidden: Trunk widths.
        leaky_slope: Negative slope of the LeakyReLUs.
    """

    def __init__(self, encoder: ObsEncoder, action_dim: int,
                 hidden: Sequence[int] = (256, 256, 128), leaky_slope: float = 0.01) -> None:
        super().__init__()
        self.encoder = encoder
        self.trunk = mlp(encoder.features_dim, hidden, leaky_slope, first=WideLinear)
        self.out = _small_init(nn.Linear(hidden[-1], action_dim))

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """``(B, action_dim)`` actions in [-1, 1]."""
        return self.from_features(self.encoder(obs))

    def from_features(self, features: torch.Tensor) -> torch.Tensor:
        """``(B, action_dim)`` actions from already encoded observations (``self.encoder(obs)``)."""
        return torch.tanh(self.out(self.trunk(features)))


class Critic(nn.Module):
    """Action value Q(s, a) with a dense branch for the action.

    Args:
        encoder: Observation encoder (owned by this critic).
        action_dim: Number of action components.
        hidden: Trunk widths.
        vector_dim: Width of the action branch.
        leaky_slope: Negative slope of the LeakyReLUs.
    """

    def __init__(self, encoder: ObsEncoder, action_dim: int,
                 hidden: Sequence[int] = (256, 256, 128), vector_dim: int = 64,
                 leaky_slope: float = 0.01) -> None:
        super().__init__()
        self.encoder = encoder
        self.action_branch = dense_branch(action_dim, vector_dim, leaky_slope)
        # First trunk layer on concat(obs features, action features), written as two
        # products: W [f; a] = W_f f + W_a a. The actor-loss backward then needs
        # only W_a's side (the obs features carry no gradient there).
        self.obs_in = WideLinear(encoder.features_dim, hidden[0])
        self.action_in = nn.Linear(vector_dim, hidden[0], bias=False)
        _concat_init(self.obs_in, self.action_in)
        self.act = nn.LeakyReLU(leaky_slope)
        self.trunk = mlp(hidden[0], hidden[1:], leaky_slope)
        self.out = _small_init(nn.Linear(hidden[-1], 1))

    def forward(self, obs: dict[str, torch.Tensor], action: torch.Tensor) -> torch.Tensor:
        """``(B, 1)`` Q values."""
        return self.from_features(self.encoder(obs), action)

    def from_features(self, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``(B, 1)`` Q values from already encoded observations (``self.encoder(obs)``)."""
        x = self.obs_in(features) + self.action_in(self.action_branch(action))
        return self.out(self.trunk(self.act(x)))


def build_actor(spec: ObsSpec, action_dim: int, cfg: NetConfig) -> Actor:
    """A fresh actor with its own encoder: what every deployable continuous policy is.

    It never sees the privileged state (:data:`PRIVILEGED_KEY`), so a deployed policy needs none; with
    ``cfg.actor_privileged`` (a teacher) it sees the privileged state and the vectors instead of the
    depth stacks.

    Raises:
        ValueError: ``actor_privileged`` without the privileged observation.
    """
    view = actor_view(spec, cfg)
    keep = None
    if cfg.actor_privileged_drop:
        dim = next(k.shape[0] for k in view.keys if k.name == PRIVILEGED_KEY)
        keep = {PRIVILEGED_KEY: privileged_keep(cfg.actor_privileged_drop, dim)}
    return Actor(build_encoder(view, cfg, keep=keep), action_dim, cfg.hidden, cfg.leaky_slope)


def actor_view(spec: ObsSpec, cfg: NetConfig) -> ObsSpec:
    """The part of ``spec`` an actor of architecture ``cfg`` reads: all but the privileged state, or, for
    a privileged actor (``cfg.actor_privileged``), the vectors and the privileged state without depth.

    Raises:
        ValueError: ``actor_privileged`` and no privileged observation.
    """
    if not cfg.actor_privileged:
        return spec.without(PRIVILEGED_KEY)
    if PRIVILEGED_KEY not in {k.name for k in spec.keys}:
        raise ValueError(f"actor_privileged=True needs the {PRIVILEGED_KEY!r} observation: make the env "
                         "with privileged=True (env_kwargs)")
    return spec.without(*(k.name for k in spec.stack_keys))


def build_critic(spec: ObsSpec, action_dim: int, cfg: NetConfig, privileged: bool = False) -> Critic:
    """A fresh Q(s, a) critic with its own encoder; ``privileged``: it also sees the privileged
    state (an asymmetric critic; the observation must then carry it)."""
    if privileged and PRIVILEGED_KEY not in {k.name for k in spec.keys}:
        raise ValueError(f"asymmetric_critic=True needs the {PRIVILEGED_KEY!r} observation: make the env "
                         "with privileged=True (env_kwargs)")
    seen = spec if privileged else spec.without(PRIVILEGED_KEY)
    if not cfg.critic_depth:
        seen = seen.without(*(k.name for k in seen.stack_keys))
    if not seen.keys:
        raise ValueError("critic_depth=False leaves the critic no input: the observation has only depth stacks")
    return Critic(build_encoder(seen, cfg), action_dim, cfg.hidden, cfg.vector_dim, cfg.leaky_slope)
