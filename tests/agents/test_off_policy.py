"""The off-policy base: every replay-based algorithm gets n-step returns, DrQ augmentation and the
asymmetric critic from one place, refuses by name what it cannot use, and resumes bit for bit with
each of them on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from gymnasium import spaces
from state_compare import assert_state_equal

from flipper_rl.agents.algorithms import dqn as dqn_module
from flipper_rl.agents.algorithms import naf as naf_module
from flipper_rl.agents.algorithms.dqn import DQN, DQNConfig
from flipper_rl.agents.algorithms.naf import NAF, NAFConfig
from flipper_rl.agents.algorithms.rsac import RSACConfig
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec
from flipper_rl.agents.off_policy import OffPolicyAgent, OffPolicyConfig
from flipper_rl.agents.protocol import Transition
from flipper_rl.agents.registry import ALGORITHMS, algorithm
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import make_config
from flipper_rl.training.envs import make_env
from flipper_rl.training.run import train

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py
BOX_KEY = "obs"
NET = NetConfig(hidden=(32, 32), vector_dim=16)


# not replay-based: DAgger (rdagger: its recurrent student), and distil (a composite of SAC and DAgger)
@pytest.mark.parametrize("algo", sorted(set(ALGORITHMS) - {"dagger", "rdagger", "distil"}))
def test_every_replay_based_algorithm_is_one_base_with_one_shared_config(algo):
    config_cls, agent_cls = algorithm(algo)
    assert issubclass(agent_cls, OffPolicyAgent) and issubclass(config_cls, OffPolicyConfig)
    shared = {f.name for f in dataclasses.fields(OffPolicyConfig)}
    assert shared <= {f.name for f in dataclasses.fields(config_cls)}
    # the update guard and the checkpoint are the base's, whatever the algorithm
    for name in ("learning", "state_dict"):
        assert getattr(agent_cls, name) is getattr(OffPolicyAgent, name), name


@pytest.mark.parametrize(("cls", "name", "value"), [
    (DQNConfig, "asymmetric_critic", True),
    (RSACConfig, "n_step", 3),
    (RSACConfig, "augment_shift_px", 2),
    (RSACConfig, "asymmetric_critic", False),
])
def test_a_shared_setting_an_algorithm_cannot_use_is_refused_by_name(cls, name, value):
    default = next(f.default for f in dataclasses.fields(cls) if f.name == name)
    match = rf"{name}={value!r} is not available to {cls.__name__} .*allowed: {default!r}"
    with pytest.raises(ValueError, match=match):
        cls(**{name: value})


@pytest.mark.parametrize(("cls", "name", "default", "bad"), [
    (DQNConfig, "tau", 1.0, 0.0),
    (DQNConfig, "updates_per_step", 0.25, 65.0),
    (RSACConfig, "buffer_size", 45000, 0),
])
def test_a_shared_setting_with_an_algorithms_own_default_keeps_the_bases_bounds(cls, name, default, bad):
    own, base = ({f.name: f for f in dataclasses.fields(c)}[name] for c in (cls, OffPolicyConfig))
    assert own.default == default and dict(own.metadata) == dict(base.metadata)
    with pytest.raises(ValueError, match=rf"^{name}={bad!r}"):
        cls(**{name: bad})


def _box_args():
    torch.manual_seed(0)
    return ObsSpec.from_space(spaces.Box(-1.0, 1.0, (3,), np.float32)), np.random.SeedSequence(0)


def _batch(actions: torch.Tensor, n: int = 64) -> Batch:
    g = torch.Generator().manual_seed(1)
    obs = torch.rand(n, 3, generator=g) * 2 - 1
    rewards = 1.0 + obs[:, :1] - actions[:, :1] ** 2
    next_obs = (obs + 0.3 * torch.randn(n, 3, generator=g)).clamp(-1, 1)
    terminated = (torch.rand(n, 1, generator=g) < 0.2).float()
    m = torch.randint(1, 4, (n, 1), generator=g)
    return Batch({BOX_KEY: obs}, actions, rewards, {BOX_KEY: next_obs}, terminated, 0.5 ** m.float())


@pytest.mark.parametrize("algo", ["naf", "dqn"])
def test_naf_and_dqn_bootstrap_an_n_step_batch_with_its_per_sample_discount(algo, monkeypatch):
    module = {"naf": naf_module, "dqn": dqn_module}[algo]
    seen = []
    real = module.td_target

    def spy(rewards, terminated, next_q, gamma):
        seen.append(gamma)
        return real(rewards, terminated, next_q, gamma)

    monkeypatch.setattr(module, "td_target", spy)
    spec, seeds = _box_args()
    if algo == "naf":
        agent = NAF(NAFConfig(network=NET, n_step=3, gamma=0.5), spec, spaces.Box(-1.0, 1.0, (2,), np.float32), seeds)
        actions = torch.rand(64, 2, generator=torch.Generator().manual_seed(2)) * 2 - 1
    else:
        agent = DQN(DQNConfig(network=NET, n_step=3, gamma=0.5), spec, spaces.Discrete(3), seeds)
        actions = torch.randint(0, 3, (64, 1), generator=torch.Generator().manual_seed(2)).float()
    assert agent.buffer.n_step == 3 and agent.buffer.gamma == 0.5
    batch = _batch(actions)
    agent.gradient_step(batch)
    assert seen[-1] is batch.discount
    agent.gradient_step(dataclasses.replace(batch, discount=None))
    assert seen[-1] == 0.5  # a one-step batch: the config's gamma


def test_naf_asymmetric_head_reads_the_privileged_state_and_its_policy_does_not():
    space = spaces.Dict({"imu": spaces.Box(-1.0, 1.0, (6,), np.float32),
                         PRIVILEGED_KEY: spaces.Box(-1.0, 1.0, (5,), np.float32)})
    spec = ObsSpec.from_space(space)
    box = spaces.Box(-1.0, 1.0, (2,), np.float32)
    for asymmetric in (False, True):
        agent = NAF(NAFConfig(network=NET, asymmetric_critic=asymmetric), spec, box, np.random.SeedSequence(0))
        head_keys = {k.split(".")[2] for k in agent.head.state_dict() if k.startswith("encoder.branches.")}
        assert (PRIVILEGED_KEY in head_keys) is asymmetric
        assert PRIVILEGED_KEY not in {k.name for k in agent.policy().spec.keys}


def _augmenting_agent(algo: str):
    """An ``algo`` agent with DrQ shifts of 2 px on the synthetic depth env, 10 steps stored (one batch due)."""
    cfg = make_config(algo=algo, overrides=dict(
        env_id=SYNTH_ID, env_kwargs={"episode_len": 20, "size": 16}, total_steps=1, learning_starts=8,
        batch_size=4, buffer_size=50, conv_filters=(4,), hidden=(16,), vector_dim=8, augment_shift_px=2))
    env = make_env(cfg.env)
    _, agent_cls = algorithm(algo)
    agent = agent_cls(cfg.agent, ObsSpec.from_space(env.observation_space), env.action_space,
                      np.random.SeedSequence(0), SYNTH_ID)
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        nxt, r, term, trunc, info = env.step(env.action_space.sample())
        agent.observe(Transition(obs, np.zeros(2, np.float32), r, nxt, term, trunc, info))
        obs = nxt
    env.close()
    return cfg, agent, agent_cls


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac", "naf"])
def test_augmentation_shifts_every_sampled_batch_from_the_agents_saved_generator(algo, monkeypatch):
    cfg, agent, agent_cls = _augmenting_agent(algo)
    seen = []
    monkeypatch.setattr(agent_cls, "gradient_step", lambda self, batch: seen.append(batch) or {})
    state = agent.state_dict()
    agent.update()
    replay = agent_cls(cfg.agent, agent.spec, agent.action_space, np.random.SeedSequence(0), SYNTH_ID)
    replay.load_state_dict(state)
    raw = replay.buffer.sample(cfg.agent.batch_size)  # the same minibatch, unshifted
    assert torch.equal(seen[0].actions, raw.actions)
    assert not torch.equal(seen[0].obs["front_depth"], raw.obs["front_depth"])  # shifted
    assert torch.equal(seen[0].obs["imu"], raw.obs["imu"])  # vectors untouched
    own = {"td3": "smooth_gen", "sac": "gen"}.get(algo, "augment_gen")
    assert own in state and ("augment_gen" in state) is (own == "augment_gen")


def test_a_run_without_augmentation_saves_no_augmentation_generator(tmp_path, pendulum_config):
    train(pendulum_config(total_steps=150), tmp_path, progress=False)
    assert "augment_gen" not in load_checkpoint(tmp_path / "last.pt", require=("agent",))["agent"]


@pytest.mark.parametrize(("algo", "env_id", "extra"), [
    ("ddpg", SYNTH_ID, {}), ("naf", SYNTH_ID, {}), ("dqn", "CartPole-v1", {"updates_per_step": 0.5}),
])
def test_a_run_with_every_shared_feature_on_resumes_bit_exactly(tmp_path, algo, env_id, extra):
    def cfg(total):
        kwargs = {"episode_len": 20, "size": 16} if env_id == SYNTH_ID else {}
        return make_config(algo=algo, overrides=dict(
            env_id=env_id, env_kwargs=kwargs, total_steps=total, learning_starts=20, batch_size=8,
            eval_every=40, eval_episodes=1, checkpoint_every=40, log_every=20, conv_filters=(4,), hidden=(16,),
            vector_dim=8, buffer_size=200, torch_threads=1, n_step=3, augment_shift_px=1, **extra))

    straight, split = tmp_path / "straight", tmp_path / "split"
    train(cfg(80), straight, progress=False)
    train(cfg(40), split, progress=False)  # split at an episode end (20-step episodes)
    train(cfg(80), split, resume=True, progress=False)
    a, b = (load_checkpoint(run / "last.pt", require=("agent",)) for run in (split, straight))
    if env_id == SYNTH_ID:  # CartPole's episodes end anywhere; its split is mid-episode
        assert_state_equal(a["agent"], b["agent"], "agent")
    assert "augment_gen" in a["agent"] and a["agent"]["n_updates"] == b["agent"]["n_updates"] > 0


def test_observe_hands_the_replay_every_field_of_the_transition(monkeypatch):
    spec, seeds = _box_args()
    agent = NAF(NAFConfig(network=NET), spec, spaces.Box(-1.0, 1.0, (2,), np.float32), seeds)
    calls = []
    monkeypatch.setattr(agent.buffer, "add", lambda *args: calls.append(args))
    obs, nxt, action = np.zeros(3, np.float32), np.ones(3, np.float32), np.full(2, 0.5, np.float32)
    agent.observe(Transition(obs, action, 2, nxt, False, True, {}, env_index=1, first=True))
    assert calls == [(obs, action, 2.0, nxt, False, True, 1, True)] and type(calls[0][2]) is float
    assert agent.steps == 1


@pytest.mark.parametrize("algo", ["sac", "dqn", "ddpg"])
def test_an_episode_starts_with_the_noise_reset_and_no_reset_options(algo, monkeypatch):
    spec, seeds = _box_args()
    space = spaces.Discrete(3) if algo == "dqn" else spaces.Box(-1.0, 1.0, (2,), np.float32)
    config_cls, agent_cls = algorithm(algo)
    agent = agent_cls(config_cls(network=NET), spec, space, seeds)
    assert (agent.noise is None) is (algo != "ddpg")
    if agent.noise is not None:
        resets = []
        monkeypatch.setattr(agent.noise, "reset", lambda: resets.append(1))
        assert agent.begin_episode() is None and resets == [1]
    else:
        assert agent.begin_episode() is None


@pytest.mark.parametrize(("algo", "generator"), [("ddpg", "augment_gen"), ("td3", "smooth_gen"), ("sac", "gen")])
def test_the_shifts_come_from_the_agents_own_generator_not_torchs_global_one(algo, generator, monkeypatch):
    _, agent, agent_cls = _augmenting_agent(algo)
    monkeypatch.setattr(agent_cls, "gradient_step", lambda self, batch: {})
    before, global_before = getattr(agent, generator).get_state(), torch.get_rng_state()
    agent.update()
    assert not torch.equal(getattr(agent, generator).get_state(), before)  # the shifts drew from it
    assert torch.equal(torch.get_rng_state(), global_before)  # and not from torch's global RNG
