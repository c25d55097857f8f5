"""The recurrent actor and its deployable policy (kind ``"recurrent"``): memory instead of frame stacks.

A recurrent actor reads *one* depth frame per camera per step (the newest frame of each
stack the env returns), the IMU and the proprioception, never the privileged state:

    x_t = encoder(o_t)                 ObsEncoder over 1-frame stacks and the vectors
    (h_t, c_t) = LSTMCell(x_t, (h_{t-1}, c_{t-1}))     zero at each episode start
    a_t = tanh(mu(h_t))                 ``head``: an ordinary Actor over the vector {"memory": h_t}

The LSTM replaces the frame stack as the policy's memory. :class:`RecurrentPolicy` holds
this network and the hidden state of the episode in progress; ``reset()`` zeroes it (the
evaluation's :class:`~flipper_rl.agents.policies.actor.PolicyController` calls it before every
episode). Depth is quantized exactly as in training (:func:`~flipper_rl.agents.obs.obs_to_tensors`
on the newest frames, as :mod:`~flipper_rl.agents.seq_replay` stores them), so acting and
training see bit-identical inputs. A checkpoint's ``policy`` entry of this kind loads with
:func:`flipper_rl.agents.policies.actor.load_policy` without the training code.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from flipper_rl.agents.encoder import build_encoder
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import Actor, build_actor
from flipper_rl.agents.obs import PRIVILEGED_KEY, KeySpec, ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, scale_action

MEMORY_KEY = "memory"
"""Key under which the LSTM output is fed to the heads (a vector entry of :func:`memory_spec`)."""

State = tuple[torch.Tensor, torch.Tensor]
"""LSTM state (h, c), each ``(B, lstm_hidden)``."""


def step_spec(spec: ObsSpec) -> ObsSpec:
    """What one step holds: ``spec`` with every frame stack cut to its newest frame ``(1, H, W)``.

    Always a Dict layout (a plain Box observation appears under its key ``obs``).
    """
    keys = tuple(KeySpec(k.name, (1, *k.shape[1:]), "stack") if k.kind == "stack" else k for k in spec.keys)
    return ObsSpec(keys, is_dict=True)


def newest_frames(spec: ObsSpec, obs: Any) -> dict[str, np.ndarray]:
    """One env observation as a :func:`step_spec` dict: the newest frame ``[-1:]`` of each stack."""
    raw = spec.as_dict(obs)
    stacks = {k.name for k in spec.stack_keys}
    return {k: np.asarray(v)[-1:] if k in stacks else v for k, v in raw.items()}


def memory_spec(hidden: int) -> ObsSpec:
    """The heads' input: the LSTM output as one vector key."""
    return ObsSpec((KeySpec(MEMORY_KEY, (hidden,), "vector"),), is_dict=True)


class RecurrentActor(nn.Module):
    """Encoder -> LSTMCell -> deterministic head tanh(mu(h)).

    Args:
        spec: The per-step layout (:func:`step_spec`; a privileged key is dropped).
        action_dim: Number of action components.
        cfg: Architecture of the encoder and the head.
        lstm_hidden: Width of the LSTM state.
        head: The head to use (SAC's ``SquashedGaussianActor.mean_actor``); default a fresh one.
    """

    def __init__(self, spec: ObsSpec, action_dim: int, cfg: NetConfig, lstm_hidden: int,
                 head: Actor | None = None) -> None:
        super().__init__()
        self.spec = spec.without(PRIVILEGED_KEY)
        self.encoder = build_encoder(self.spec, cfg)
        self.lstm = nn.LSTMCell(self.encoder.features_dim, lstm_hidden)
        self.head = head if head is not None else build_actor(memory_spec(lstm_hidden), action_dim, cfg)
        self.hidden = lstm_hidden

    def zero_state(self, batch: int, device: torch.device | str = "cpu") -> State:
        z = torch.zeros(batch, self.hidden, device=device)
        return z, z.clone()

    def step(self, obs: dict[str, torch.Tensor], state: State | None) -> tuple[torch.Tensor, State]:
        """One step for a batch of observations: ``(h_t (B, hidden), (h_t, c_t))``."""
        x = self.encoder(obs)
        state = self.lstm(x, state if state is not None else self.zero_state(len(x), x.device))
        return state[0], state

    def unroll(self, obs: dict[str, torch.Tensor], reset: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        """Run over sequences: ``obs`` values ``(B, S, ...)``, ``reset`` ``(B, S)`` (1: zero the state
        before that step, e.g. an episode start). Returns the outputs ``(B, S, hidden)`` and the last state."""
        b, s = reset.shape
        if s == 0:
            return reset.new_zeros(b, 0, self.hidden), state
        x = self.encoder({k: v.flatten(0, 1) for k, v in obs.items()}).view(b, s, -1)  # one conv batch
        # LSTMCell's function (gates i, f, g, o), with the input side as one product for all steps:
        # per-step input products (and their weight gradients) made the unroll 2x slower
        lstm = self.lstm
        gates_x = F.linear(x, lstm.weight_ih, lstm.bias_ih)
        h, c = state
        outs = []
        for t in range(s):
            keep = 1.0 - reset[:, t, None]
            h, c = h * keep, c * keep
            i, f, g, o = (gates_x[:, t] + F.linear(h, lstm.weight_hh, lstm.bias_hh)).chunk(4, dim=1)
            c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
            h = torch.sigmoid(o) * torch.tanh(c)
            outs.append(h)
        return torch.stack(outs, dim=1), (h, c)

    def forward(self, obs: dict[str, torch.Tensor], state: State | None = None) -> tuple[torch.Tensor, State]:
        """Deterministic action tanh(mu(h_t)) ``(B, action_dim)`` and the new state."""
        h, state = self.step(obs, state)
        return self.head({MEMORY_KEY: h}), state


def window_memories(actor: RecurrentActor, obs: dict[str, torch.Tensor], reset: torch.Tensor,
                    burn_in: int) -> torch.Tensor:
    """LSTM outputs ``(B, S - burn_in, hidden)`` over sampled windows (:class:`~flipper_rl.agents.seq_replay.SeqBatch`
    ``obs`` and ``reset``, ``(B, S, ...)``): the first ``burn_in`` rows unrolled from the zero state without
    gradient (they only warm the memory up), the rest with gradient (R2D2's burn-in)."""
    actor_obs = {k.name: obs[k.name] for k in actor.spec.keys}
    with torch.no_grad():
        _, state = actor.unroll({k: v[:, :burn_in] for k, v in actor_obs.items()}, reset[:, :burn_in],
                                actor.zero_state(len(reset), reset.device))
    h, _ = actor.unroll({k: v[:, burn_in:] for k, v in actor_obs.items()}, reset[:, burn_in:], state)
    return h


class RecurrentPolicy:
    """obs (as the env returns it) -> env-scale action tanh(mu(h_t)), keeping the episode's memory.

    Same interface as :class:`~flipper_rl.agents.policies.actor.Policy` (call, ``check_spaces``,
    payloads), plus ``reset()``, which forgets the episode (call it before each one).

    Args: as :class:`~flipper_rl.agents.policies.actor.Policy`'s, with ``actor`` the recurrent actor
    and ``spec`` the env's observation layout (4-frame stacks as the env gives them).
    """

    kind = "recurrent"

    def __init__(self, actor: RecurrentActor, spec: ObsSpec, action_low: np.ndarray, action_high: np.ndarray,
                 network: NetConfig, algo: str = "", env_id: str = "", env_kwargs: dict[str, Any] | None = None,
                 device: str | torch.device = "cpu") -> None:
        self.actor, self.spec = actor, spec.without(PRIVILEGED_KEY)
        self.step_spec = step_spec(self.spec)
        self.network, self.device = network, torch.device(device)
        self.algo, self.env_id, self.env_kwargs = algo, env_id, dict(env_kwargs or {})
        self.low = np.asarray(action_low, np.float32)
        self.high = np.asarray(action_high, np.float32)
        self.state: State | None = None

    def reset(self) -> None:
        """Forget the episode: the next call starts from the zero state."""
        self.state = None

    def __call__(self, obs: Any) -> np.ndarray:
        """Action for the next observation of the episode, in the env's units."""
        x = obs_to_tensors(self.step_spec, newest_frames(self.spec, obs), self.device)
        with torch.inference_mode():
            action, self.state = self.actor(x, self.state)
        return scale_action(action.float().cpu().numpy()[0], self.low, self.high)

    check_spaces = Policy.check_spaces  # the same refusal (it reads spec, low, high and env_id only)

    def to_payload(self) -> dict[str, Any]:
        """The checkpoint ``policy`` entry (weights copied to the CPU)."""
        return {"kind": self.kind, "algo": self.algo, "network": self.network.to_json(),
                "lstm_hidden": self.actor.hidden, "obs_spec": self.spec.to_json(),
                "action_low": self.low.tolist(), "action_high": self.high.tolist(), "env_id": self.env_id,
                "env_kwargs": self.env_kwargs,
                "state_dict": {k: v.detach().cpu().clone() for k, v in self.actor.state_dict().items()}}

    @classmethod
    def from_payload(cls, entry: dict[str, Any]) -> RecurrentPolicy:
        """Rebuild from a checkpoint's ``policy`` entry of this kind."""
        network = NetConfig.from_json(entry["network"])
        spec = ObsSpec.from_json(entry["obs_spec"])
        low, high = np.asarray(entry["action_low"]), np.asarray(entry["action_high"])
        actor = RecurrentActor(step_spec(spec), len(low), network, int(entry["lstm_hidden"]))
        actor.load_state_dict(entry["state_dict"])
        return cls(actor.eval(), spec, low, high, network, entry.get("algo", ""), entry.get("env_id", ""),
                   entry.get("env_kwargs", {}))

