"""The off-policy base: everything a replay-based algorithm shares, written once.

In the spirit of Stable-Baselines3's ``OffPolicyAlgorithm``: an algorithm that learns from a replay
memory subclasses :class:`OffPolicyAgent` (and its settings :class:`OffPolicyConfig`) and writes
only what is its own:

* ``build()``: its networks and optimisers (in the order they draw from torch's global RNG),
  and its exploration noise, if any;
* ``explore(obs)``: its exploring action once the random warm-up is over;
* ``gradient_step(batch)``: one update on a minibatch, returning detached scalar metrics;
* ``policy()``: the deployable policy;
* the class attributes ``SEED_STREAMS`` (its named random streams, in spawn order) and ``SAVED``
  (the attributes a checkpoint holds besides what the base saves).

The base does the rest, the same way for every algorithm: the seeded streams, the random
warm-up (uniform actions until ``learning_starts``), ``observe`` (each step into the replay, on
its env's stream), the update guard and the update-to-data schedule, DrQ augmentation of every
sampled batch (``augment_shift_px``), n-step returns (``n_step``: the replay sums the window and
``batch.discounts`` gives the bootstrap discount), the asymmetric critic's switch
(``asymmetric_critic``: the algorithm builds its critic on the privileged state), the counters,
and ``state_dict`` / ``load_state_dict`` over the declared attributes, bit for bit.

An algorithm that cannot use one of the shared settings says why in its config's ``UNSUPPORTED``
(field -> reason); a value other than the default is then refused by name.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from flipper_rl.agents.augment import augment_batch
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import check_batch_fits
from flipper_rl.agents.encoder import input_memory_format
from flipper_rl.agents.heads import UpdateSchedule, run_updates
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import action_bounds
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.validation import bounds, validate_fields


@dataclass
class OffPolicyConfig:
    """The settings every replay-based algorithm shares (its own come in its subclass)."""

    RESUME_MAY_CHANGE: ClassVar[tuple[str, ...]] = ()
    """Fields of this config a resumed run may change (none: every one shapes the learning)."""
    UNSUPPORTED: ClassVar[dict[str, str]] = {}
    """Shared fields the algorithm cannot change, with the reason: only its default is accepted."""

    network: NetConfig = field(default_factory=NetConfig)
    """Architecture of the algorithm's networks (each has its own encoder)."""
    tau: float = field(default=5e-3, metadata=bounds(gt=0, le=1))
    """Target-network soft-update rate: theta' <- tau theta + (1 - tau) theta'."""
    gamma: float = field(default=0.99, metadata=bounds(ge=0, le=1))
    """Discount factor."""
    n_step: int = field(default=1, metadata=bounds(ge=1, le=100))
    """Steps per TD target: r_t + ... + gamma^(m-1) r_(t+m-1) + gamma^m Q', m = n or fewer at an episode end."""
    batch_size: int = field(default=64, metadata=bounds(ge=1, le=65_536))
    """Minibatch size of each gradient update."""
    buffer_size: int = field(default=45000, metadata=bounds(ge=1, le=2_000_000))
    """Replay capacity in transitions (each holds 4-frame observations; ~2.6 kB on the stairs)."""
    learning_starts: int = field(default=1000, metadata=bounds(ge=0, le=1_000_000_000))
    """Env steps before the first gradient update."""
    updates_per_step: float = field(default=1.0, metadata=bounds(ge=0, le=64))
    """Gradient updates per env step (update-to-data ratio; 0.5 = one every 2 steps)."""
    random_warmup: bool = True
    """Uniform random actions until ``learning_starts`` (False: the algorithm's own exploration from step 0)."""
    augment_shift_px: int = field(default=0, metadata=bounds(ge=0, le=8))
    """DrQ random shift of the depth stacks in every update, up to this many pixels (0: off)."""
    asymmetric_critic: bool = False
    """The critic also sees the env's privileged state (env_kwargs ``privileged=true``); the policy
    never does (Pinto et al. 2018)."""

    def __post_init__(self) -> None:
        validate_fields(self)  # a network that is not a NetConfig is refused here, by name
        check_batch_fits(self)
        defaults = {f.name: f.default for f in dataclasses.fields(self)}  # the algorithm's own defaults
        for name, why in self.UNSUPPORTED.items():
            if getattr(self, name) != defaults[name]:
                raise ValueError(f"{name}={getattr(self, name)!r} is not available to {type(self).__name__} "
                                 f"({why}); allowed: {defaults[name]!r}")


def own_default(name: str, default: Any) -> Any:
    """The shared field ``name`` with an algorithm's own default, in a subclass of :class:`OffPolicyConfig`:
    its bounds stay the base's, written once (``tau: float = own_default("tau", 1.0)``)."""
    return field(default=default, metadata={f.name: f for f in dataclasses.fields(OffPolicyConfig)}[name].metadata)


def _saved(obj: Any) -> Any:
    """What a checkpoint holds of one declared attribute."""
    if obj is None:
        return None
    if isinstance(obj, nn.Module | torch.optim.Optimizer):
        return obj.state_dict()
    if isinstance(obj, torch.Generator):
        return obj.get_state()
    if isinstance(obj, torch.Tensor):
        return obj.detach().clone()
    return obj.state_dict()  # exploration noise, replay


def _restore(obj: Any, state: Any) -> None:
    """Put ``state`` (from :func:`_saved`) back into ``obj`` without touching ``state``."""
    if obj is None:
        return
    if isinstance(obj, torch.optim.Optimizer):  # optimisers keep the given tensors: copy them
        obj.load_state_dict(copy.deepcopy(state))
    elif isinstance(obj, torch.Generator):
        obj.set_state(state)
    elif isinstance(obj, torch.Tensor):
        with torch.no_grad():
            obj.copy_(state)
    else:
        obj.load_state_dict(state)


class OffPolicyAgent:
    """A replay-based agent (implements :class:`~flipper_rl.agents.protocol.Agent`); subclass it.

    Args:
        config: The algorithm's settings (an :class:`OffPolicyConfig`).
        spec: Observation layout (from the env's observation space).
        action_space: The env's action space; a 1-D finite Box unless the algorithm says otherwise
            (:meth:`action_layout`). The agent acts in [-1, 1] per component.
        seeds: Seed sequence of every draw of the agent, spawned into ``SEED_STREAMS``.
        env_id: Gymnasium id of the training env (recorded in the policy).
        device: Torch device of the networks and batches.

    Networks are initialised from torch's global RNG: the skeleton seeds it before construction.
    """

    ends_itself: ClassVar[bool] = False
    """Runs until the loop's ``total_steps``."""
    needs_env: ClassVar[bool] = False
    """Acts on observations only (never on the env's true state or reset options)."""
    one_episode_at_a_time: ClassVar[bool] = False
    """Keeps no per-episode state in ``act``: any number of envs may step."""
    SEED_STREAMS: ClassVar[tuple[str, ...]] = ("replay", "warmup")
    """Names of the agent's random streams, in the order they are spawned from ``seeds`` (changing
    the order changes every run). ``replay`` seeds the replay's sampler, ``warmup`` the numpy
    generator ``rng`` (warm-up actions); an ``augment`` stream is always spawned after them."""
    AUGMENT_GENERATOR: ClassVar[str | None] = None
    """Attribute name of the algorithm's own torch generator that draws the DrQ shifts too (None:
    the base makes ``augment_gen`` from the ``augment`` stream when augmentation is on, and saves it)."""
    SAVED: ClassVar[tuple[str, ...]] = ()
    """Attributes a checkpoint holds by name besides the replay, the warm-up generator ``rng`` and
    the counters: modules, optimisers, noise, torch generators, tensors (None entries are saved as None)."""

    def __init__(self, config: OffPolicyConfig, spec: ObsSpec, action_space: spaces.Space,
                 seeds: np.random.SeedSequence, env_id: str = "", device: str = "cpu") -> None:
        self.cfg, self.spec, self.env_id, self.action_space = config, spec, env_id, action_space
        self.device = torch.device(device)
        self.action_dim = self.action_layout(action_space)
        names = (*self.SEED_STREAMS, "augment")
        children = seeds.spawn(len(names))
        self.streams = {name: children[i] for i, name in enumerate(names)}
        self.noise = None  # exploration noise, reset at every episode start where an algorithm has one
        self.build()
        self.buffer = self.make_replay()
        self.rng = np.random.default_rng(self.streams["warmup"])
        self.schedule = UpdateSchedule(config.updates_per_step)
        self.augment_gen = None
        if config.augment_shift_px and self.AUGMENT_GENERATOR is None:
            self.augment_gen = self.torch_stream("augment")
        self.steps, self.n_updates = 0, 0
        self.finished, self.milestone = False, False

    # --- what an algorithm writes ---------------------------------------------------------
    def action_layout(self, action_space: spaces.Space) -> int:
        """Action components the replay stores; sets the bounds ``low``/``high`` (a Box by default)."""
        self.low, self.high = action_bounds(action_space)
        return len(self.low)

    def build(self) -> None:
        """Create the networks, optimisers and exploration noise (the algorithm's own)."""
        raise NotImplementedError

    def explore(self, obs: Any) -> np.ndarray:
        """The exploring action after the warm-up; by default the deterministic action plus the
        exploration noise, clipped to [-1, 1] (DDPG, TD3, NAF)."""
        mu = self.deterministic(obs_to_tensors(self.spec, obs, self.device))
        return np.clip(mu + self.noise.sample(), -1.0, 1.0).astype(np.float32)

    def gradient_step(self, batch: Any) -> dict[str, torch.Tensor]:
        """One update on ``batch``; returns detached scalar diagnostics."""
        raise NotImplementedError

    def policy(self) -> Any:
        """The deployable deterministic policy as it stands (shares the live weights)."""
        raise NotImplementedError

    @property
    def memory_format(self) -> torch.memory_format:
        """Layout the replay gives depth batches in (the conv branch's)."""
        return input_memory_format(self.cfg.network.net)

    def make_replay(self) -> Any:
        """The replay memory: transitions, frames stored once, n-step windows per env stream."""
        c = self.cfg
        return ReplayBuffer(self.spec, self.action_dim, c.buffer_size,
                            seed=int(self.streams["replay"].generate_state(1)[0]),
                            memory_format=self.memory_format, device=self.device, n_step=c.n_step, gamma=c.gamma)

    def warmup_action(self) -> np.ndarray:
        """A uniform random action in [-1, 1] (warm-up)."""
        return self.rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)

    # --- shared pieces an algorithm calls -------------------------------------------------
    @torch.inference_mode()
    def deterministic(self, obs: dict[str, torch.Tensor]) -> np.ndarray:
        """The actor's deterministic action in [-1, 1] for a batch-of-one observation dict."""
        return self.actor(obs).float().cpu().numpy()[0]

    def torch_stream(self, name: str) -> torch.Generator:
        """A torch generator seeded from the named stream: reproducible, saved, and independent of
        torch's global RNG."""
        return torch.Generator(self.device).manual_seed(int(self.streams[name].generate_state(1)[0]))

    # --- the Agent protocol ---------------------------------------------------------------
    def begin_episode(self) -> dict | None:
        if self.noise is not None:
            self.noise.reset()
        return None

    def act(self, obs: Any, env: Any = None) -> np.ndarray:
        """Exploring action: uniform random during the warm-up, else the algorithm's exploration."""
        if self.cfg.random_warmup and self.steps < self.cfg.learning_starts:
            return self.warmup_action()
        return self.explore(obs)

    def observe(self, t: Transition) -> None:
        self.buffer.add(t.obs, t.action, float(t.reward), t.next_obs, t.terminated, t.truncated,
                        t.env_index, t.first)
        self.steps += 1

    def learning(self) -> bool:
        """Gradient steps are due: ``learning_starts`` steps taken and a batch stored."""
        return self.steps >= self.cfg.learning_starts and len(self.buffer) >= self.cfg.batch_size

    def update(self) -> dict[str, float]:
        """The due gradient steps once :meth:`learning` (mean metrics)."""
        if not self.learning():
            return {}
        return run_updates(self._augmented_step, self.buffer, self.cfg.batch_size, self.schedule.due())

    def _augmented_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        pad = self.cfg.augment_shift_px
        if not pad:
            return self.gradient_step(batch)
        generator = self.augment_gen if self.AUGMENT_GENERATOR is None else getattr(self, self.AUGMENT_GENERATOR)
        return self.gradient_step(augment_batch(batch, self.spec, pad, generator))

    @property
    def update_credit(self) -> float:
        """Fraction of a gradient step carried over to the next env step."""
        return self.schedule.credit

    @update_credit.setter
    def update_credit(self, value: float) -> None:
        self.schedule.credit = value

    # --- checkpoints ----------------------------------------------------------------------
    def _saved_names(self) -> tuple[str, ...]:
        return (*self.SAVED, "augment_gen") if self.augment_gen is not None else self.SAVED

    def state_dict(self) -> dict[str, Any]:
        """The declared attributes, replay, warm-up RNG and counters: enough to continue bit for bit."""
        return {**{name: _saved(getattr(self, name)) for name in self._saved_names()},
                "replay": self.buffer.state_dict(), "rng": self.rng.bit_generator.state,
                "steps": self.steps, "n_updates": self.n_updates, "update_credit": self.schedule.credit}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (same architecture and settings)."""
        for name in self._saved_names():
            _restore(getattr(self, name), state[name])
        self.buffer.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]
        self.steps, self.n_updates = int(state["steps"]), int(state["n_updates"])
        self.schedule.credit = float(state["update_credit"])
