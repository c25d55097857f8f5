"""Recurrent SAC: update directions on a fixed batch of windows, the memory of the deployed policy,
its round trip on the stairs env, refusals, bit-exact resume, runs through the skeleton, learning."""

from __future__ import annotations

import copy
import csv

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from state_compare import assert_state_equal

from flipper_rl.agents.algorithms import rsac as rsac_module
from flipper_rl.agents.algorithms.rsac import RSAC, RSACConfig
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import Policy, PolicyController, load_policy
from flipper_rl.agents.policies.recurrent import MEMORY_KEY, RecurrentPolicy, newest_frames
from flipper_rl.control.evaluation import evaluate
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import make_config
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py
STAIRS_ID = "flipper_rl/FlipperStairs-v0"
VEC_SPACE = spaces.Dict({"obs": spaces.Box(-1.0, 1.0, (3,), np.float32),
                         PRIVILEGED_KEY: spaces.Box(-1.0, 1.0, (3,), np.float32)})
ACTION_SPACE = spaces.Box(-1.0, 1.0, (2,), np.float32)
NET = NetConfig(hidden=(32, 32), vector_dim=16, critic_depth=False)


def _agent(space=VEC_SPACE, **overrides) -> RSAC:
    torch.manual_seed(0)
    values = dict(network=NET, lstm_hidden=16, burn_in=2, train_len=4, batch_size=32, buffer_size=500,
                  learning_starts=0)
    cfg = RSACConfig(**{**values, **overrides})
    return RSAC(cfg, ObsSpec.from_space(space), ACTION_SPACE, np.random.SeedSequence(0))


def _reward(p: np.ndarray, a: np.ndarray) -> float:
    """A fixed function of (state, action) with a state-dependent best action."""
    return float(1.0 + p[0] - (a[0] - 0.5 * p[1]) ** 2 - (a[1] + 0.3) ** 2)


def _fill(agent: RSAC, steps: int = 300, seed: int = 1) -> None:
    """Random-walk episodes of random lengths straight into the agent's replay."""
    rng = np.random.default_rng(seed)

    def obs(x):
        return {"obs": x.astype(np.float32), PRIVILEGED_KEY: x.astype(np.float32)}

    x = rng.uniform(-1, 1, 3)
    for _ in range(steps):
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        nx = np.clip(x + 0.1 * rng.standard_normal(3), -1, 1)
        terminated, done = rng.random() < 0.05, rng.random() < 0.15
        agent.buffer.add(obs(x), a, _reward(x, a), obs(nx), terminated, terminated or done)
        x = rng.uniform(-1, 1, 3) if (terminated or done) else nx


def _train_rows(agent: RSAC, batch, key: str) -> dict[str, torch.Tensor]:
    b0, n = agent.cfg.burn_in, agent.cfg.train_len
    return {k: v[:, b0 + (key == "next"):b0 + (key == "next") + n].flatten(0, 1) for k, v in batch.obs.items()}


def _fit_critic(agent: RSAC, batch, steps: int = 300) -> None:
    """Regress both critics on the immediate reward so Q has a real action gradient (own Adam)."""
    p, a, r = _train_rows(agent, batch, "now"), batch.actions.flatten(0, 1), batch.rewards.flatten(0, 1)
    opt = torch.optim.Adam(agent.critic.parameters(), lr=1e-2)
    for _ in range(steps):
        loss = sum(((q - r) ** 2).mean() for q in agent.critic(p, a))
        opt.zero_grad()
        loss.backward()
        opt.step()


# --- update directions on one fixed batch of windows -------------------------------------------
def test_critic_loss_falls_on_a_fixed_batch():
    agent = _agent(critic_lr=3e-3, gamma=0.5)
    _fill(agent)
    batch = agent.buffer.sample(32)
    assert 0 < batch.mask.mean() < 1  # windows that end inside the episode: padding is exercised
    losses = [float(agent.gradient_step(batch)["critic_loss"]) for _ in range(50)]
    assert losses[-1] < 0.5 * losses[0], losses[::10]


def test_one_actor_step_raises_the_soft_objective():
    agent = _agent(gamma=0.5, actor_lr=1e-3)
    _fill(agent)
    batch = agent.buffer.sample(32)
    _fit_critic(agent, batch)
    old_actor, old_gauss, alpha = copy.deepcopy(agent.actor), copy.deepcopy(agent.gauss), agent.alpha
    states = []  # generator state before each policy sample: the 2nd is the actor loss's draw
    sample = agent.gauss.sample

    def recording(memory, generator=None):
        states.append(generator.get_state())
        return sample(memory, generator)

    agent.gauss.sample = recording
    agent.gradient_step(batch)
    agent.gauss.sample = sample
    p, mask = _train_rows(agent, batch, "now"), batch.mask.flatten(0, 1)

    def objective(actor, gauss) -> float:  # E[min Q(p, a~) - alpha log pi(a~|h)] over the counted steps
        saved = agent.actor, agent.gauss
        agent.actor, agent.gauss = actor, gauss
        try:
            with torch.no_grad():
                h = agent.memories(batch)[:, :-1].flatten(0, 1)
                a, logp = gauss.sample({MEMORY_KEY: h}, torch.Generator().set_state(states[1]))
                return float(((agent.critic.min_q(p, a) - alpha * logp) * mask).sum() / mask.sum())
        finally:
            agent.actor, agent.gauss = saved

    assert objective(agent.actor, agent.gauss) > objective(old_actor, old_gauss)


def test_target_bootstraps_from_the_next_state_and_the_next_memory(monkeypatch):
    agent = _agent(gamma=0.9)
    _fill(agent)
    batch = agent.buffer.sample(32)
    with torch.no_grad():  # expected: min Q'(p_{t+1}, a') - alpha log pi(a'|h_{t+1}), a' ~ pi(.|h_{t+1})
        h_next = agent.memories(batch)[:, 1:].flatten(0, 1)
        a, logp = agent.gauss.sample({MEMORY_KEY: h_next}, torch.Generator().set_state(agent.gen.get_state()))
        expected = agent.critic_target.min_q(_train_rows(agent, batch, "next"), a) - agent.alpha * logp
    seen = {}
    real = rsac_module.td_target

    def spy(rewards, terminated, next_q, gamma):
        seen["next_q"], seen["rewards"] = next_q.clone(), rewards.clone()
        return real(rewards, terminated, next_q, gamma)

    monkeypatch.setattr(rsac_module, "td_target", spy)
    agent.gradient_step(batch)
    torch.testing.assert_close(seen["next_q"], expected, rtol=1e-6, atol=1e-6)
    assert torch.equal(seen["rewards"], batch.rewards.flatten(0, 1))


def test_padding_does_not_reach_the_update():
    """Whatever lies in the masked steps and the rows after them, the update is bit for bit the same."""
    agent, twin = _agent(), _agent()
    _fill(agent)
    batch = agent.buffer.sample(32)
    assert (batch.mask == 0).any()
    noisy = copy.deepcopy(batch)
    pad = noisy.mask == 0
    noisy.rewards[pad], noisy.terminated[pad] = 1e3, 1.0
    noisy.actions[pad.expand_as(noisy.actions)] = -0.7
    b0 = agent.cfg.burn_in
    for b, counted in enumerate(batch.mask[:, :, 0].sum(1).long().tolist()):
        for k in ("obs", PRIVILEGED_KEY):  # rows past the last counted step's next observation
            noisy.obs[k][b, b0 + counted + 1:] = 0.9
    m1, m2 = agent.gradient_step(batch), twin.gradient_step(noisy)
    assert all(torch.equal(m1[k], m2[k]) for k in m1)
    for x, y in zip(agent.state_dict()["actor"].values(), twin.state_dict()["actor"].values(), strict=True):
        assert torch.equal(x, y)


def test_alpha_falls_while_the_entropy_is_above_its_target():
    agent = _agent(initial_alpha=0.5)
    _fill(agent)
    batch = agent.buffer.sample(32)
    metrics = [agent.gradient_step(batch) for _ in range(3)]
    assert metrics[0]["entropy"] > agent.target_entropy and agent.alpha < 0.5
    assert _agent(initial_alpha=0.3, autotune=False).alpha == pytest.approx(0.3)


# --- the memory ---------------------------------------------------------------------------------
def _spread(agent: RSAC) -> None:
    """Weights away from the near-zero initial actions."""
    with torch.no_grad():
        agent.actor.head.out.weight.normal_(0, 1.0)


def test_unroll_equals_acting_step_by_step():
    agent = _agent()
    _fill(agent, 100)
    batch = agent.buffer.sample(8)
    actor_obs = {k.name: batch.obs[k.name] for k in agent.actor_spec.keys}
    with torch.no_grad():
        h, _ = agent.actor.unroll(actor_obs, batch.reset, agent.actor.zero_state(8))
        state, outs = None, []
        for t in range(batch.reset.shape[1]):
            keep = 1.0 - batch.reset[:, t, None]
            state = None if state is None else (state[0] * keep, state[1] * keep)
            out, state = agent.actor.step({k: v[:, t] for k, v in actor_obs.items()}, state)
            outs.append(out)
    torch.testing.assert_close(h, torch.stack(outs, 1), rtol=1e-5, atol=1e-6)


def test_the_policy_remembers_and_reset_forgets():
    agent = _agent()
    _spread(agent)
    policy = agent.policy()
    x, y = ({"obs": np.full(3, v, np.float32), PRIVILEGED_KEY: np.zeros(3, np.float32)} for v in (0.3, -0.9))
    first = policy(x)
    assert not np.array_equal(policy(x), first)  # the same observation, one step of history later
    policy.reset()
    policy(y)
    policy(y)
    assert not np.array_equal(policy(x), first)
    policy.reset()
    np.testing.assert_array_equal(policy(x), first)
    controller = PolicyController(policy)
    controller.act(y, None)
    controller.reset(0)  # what every evaluation episode starts with
    np.testing.assert_array_equal(controller.act(x, None), first)


def test_warm_up_actions_are_random_and_still_advance_the_memory():
    agent = _agent(learning_starts=10)
    _spread(agent)
    policy = agent.policy()
    agent.begin_episode()
    for v in (0.1, 0.5, -0.4):
        obs = {"obs": np.full(3, v, np.float32), PRIVILEGED_KEY: np.zeros(3, np.float32)}
        a = agent.act(obs)
        policy(obs)
    assert a.shape == (2,) and np.abs(a).max() <= 1
    torch.testing.assert_close(agent.state[0], policy.state[0])  # the memory the policy would have
    agent.begin_episode()
    assert agent.state is None


def test_policy_round_trip_on_the_stairs_env():
    env = gym.make(STAIRS_ID, privileged=True, proprioception=True)
    agent = _agent(env.observation_space, network=NetConfig(conv_filters=(4, 8), hidden=(32,), vector_dim=8,
                                                            critic_depth=False))
    _spread(agent)
    policy = agent.policy()
    loaded = Policy.from_payload({"policy": policy.to_payload()})
    assert isinstance(loaded, RecurrentPolicy) and loaded.algo == "rsac"
    assert [k.shape for k in loaded.step_spec.stack_keys] == [(1, 34, 34), (1, 34, 34)]
    plain = gym.make(STAIRS_ID, proprioception=True)  # deploys where no privileged state exists
    loaded.check_spaces(plain.observation_space, plain.action_space, "plain")
    with pytest.raises(ValueError, match="observations"):
        loaded.check_spaces(gym.make(STAIRS_ID).observation_space, plain.action_space, "no proprio")
    for p in (policy, loaded):
        p.reset()
    obs, _ = env.reset(seed=3)
    actions = []
    for _ in range(12):
        a, b = policy(obs), loaded(obs)
        np.testing.assert_array_equal(a, b)
        actions.append(a)
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    assert np.ptp(np.stack(actions), axis=0).min() > 0  # the actions change along the episode
    # the actor saw the newest frames quantized as in replay
    x = obs_to_tensors(loaded.step_spec, newest_frames(loaded.spec, obs))
    assert x["front_depth"].shape == (1, 1, 34, 34)


# --- refusals -----------------------------------------------------------------------------------
@pytest.mark.parametrize(("values", "names"), [
    ({"burn_in": -1}, ["burn_in", ">= 0"]),
    ({"burn_in": 257}, ["burn_in", "<= 256"]),
    ({"train_len": 0}, ["train_len", ">= 1"]),
    ({"train_len": 1000}, ["train_len", "<= 256"]),
    ({"lstm_hidden": 0}, ["lstm_hidden"]),
    ({"burn_in": 100, "train_len": 100, "buffer_size": 150}, ["burn_in", "train_len", "buffer_size"]),
    ({"batch_size": 600, "buffer_size": 500}, ["batch_size", "buffer_size"]),
])
def test_bad_settings_are_refused_by_name(values, names):
    with pytest.raises(ValueError) as info:
        RSACConfig(**values)
    for name in names:
        assert name in str(info.value)
    with pytest.raises(ValueError, match=names[0]):
        make_config(algo="rsac", sets=[f"{k}={v}" for k, v in values.items()])


def test_an_env_without_privileged_state_is_refused():
    with pytest.raises(ValueError, match=r"privileged=True \(env_kwargs\)") as info:
        _agent(spaces.Dict({"obs": spaces.Box(-1.0, 1.0, (3,), np.float32)}))
    assert "env_id" in str(info.value)


def test_several_envs_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"num_envs=2: RSAC .*num_envs=1"):
        train(_synth(num_envs=2), tmp_path, progress=False)


# --- runs through the skeleton ----------------------------------------------------------------
def _synth(**overrides):
    values = dict(env_id=SYNTH_ID, env_kwargs={"episode_len": 20, "proprio": True, "privileged": True},
                  total_steps=120, learning_starts=40, batch_size=4, burn_in=2, train_len=4, lstm_hidden=8,
                  eval_every=40, eval_episodes=1, checkpoint_every=40, log_every=20, conv_filters=(4, 8),
                  hidden=(32,), vector_dim=8, buffer_size=300, torch_threads=1)
    return make_config(algo="rsac", overrides={**values, **overrides})


def _rows(run) -> list[tuple[int, str, str]]:
    with open(run / "metrics.csv", newline="") as f:
        return [(int(r[0]), r[1], r[2]) for r in list(csv.reader(f))[1:] if not r[1].startswith("perf/")]


def test_resume_equals_uninterrupted(tmp_path):
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(_synth(), straight, progress=False)
    train(_synth(total_steps=80), split, progress=False)
    train(_synth(), split, resume=True, progress=False)
    a, b = (load_checkpoint(run / "last.pt", require=("agent",)) for run in (split, straight))
    assert_state_equal(a["agent"], b["agent"], "agent")  # networks, target, optimisers, alpha, replay, RNGs
    for key in ("step", "episode", "updates", "best_key", "next_eval", "next_checkpoint"):
        assert a["run"][key] == b["run"][key], key
    assert a["rng"] == b["rng"] and torch.equal(a["torch_rng"], b["torch_rng"])
    assert a["agent"]["n_updates"] == 120 - 40 + 1 and float(a["agent"]["log_alpha"]) != 0.0
    assert _rows(split) == _rows(straight)


def test_short_run_on_the_stairs_ends_with_a_loadable_policy(tmp_path):
    cfg = make_config("recurrent", overrides=dict(
        total_steps=300, learning_starts=100, max_episode_steps=40, batch_size=4, burn_in=2, train_len=4,
        lstm_hidden=8, conv_filters=(4, 8), hidden=(32,), vector_dim=8, buffer_size=1000, eval_every=None,
        eval_episodes=1, log_every=100, env_kwargs={"terrain": "train", "proprioception": True,
                                                    "privileged": True}))
    summary = train(cfg, tmp_path, progress=False)
    assert summary["steps"] == 300 and summary["updates"] == 300 - 100 + 1
    metrics = read_metrics(tmp_path)
    assert {"train/critic_loss", "train/actor_loss", "train/alpha", "train/entropy", "eval/return"} <= set(metrics)
    assert np.all(np.isfinite(metrics["train/critic_loss"][1]))
    policy = load_policy(tmp_path)
    assert isinstance(policy, RecurrentPolicy) and policy.algo == "rsac"
    assert policy.env_kwargs["privileged"] is True and PRIVILEGED_KEY not in {k.name for k in policy.spec.keys}
    env = gym.make(STAIRS_ID, proprioception=True)
    policy.check_spaces(env.observation_space, env.action_space, "stairs")
    policy.reset()
    action = policy(env.reset(seed=0)[0])
    assert action.shape == (2,) and np.all(np.abs(action) <= 1)


# --- learning: Pendulum without its velocity, where memory is needed -------------------------------
class _NoVelocity(gym.ObservationWrapper):
    """Pendulum-v1 whose actor sees only (cos, sin) of the angle; the full state is the privileged key."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = spaces.Dict({"obs": spaces.Box(-1.0, 1.0, (2,), np.float32),
                                              PRIVILEGED_KEY: env.observation_space})

    def observation(self, obs):
        return {"obs": obs[:2].astype(np.float32), PRIVILEGED_KEY: obs.astype(np.float32)}


NO_VEL_ID = "PendulumNoVelocity-v0"
if NO_VEL_ID not in gym.registry:
    gym.register(NO_VEL_ID, entry_point=lambda **kw: _NoVelocity(gym.make("Pendulum-v1", **kw)))


@pytest.mark.slow
def test_rsac_learns_pendulum_without_velocity(tmp_path):
    # seed 0: eval returns -1059 (random) at 1000 steps, -454 at 4000, -184 at 6000; -163 on the 10 seeds
    # below, ~90 s on a loaded 2-core machine. SAC with the same asymmetric critic but no memory reached
    # -785 at best (-1050 on the 10 seeds): without the velocity, the actor needs its memory.
    cfg = make_config(algo="rsac", overrides=dict(
        env_id=NO_VEL_ID, total_steps=6000, learning_starts=1000, eval_every=1000, eval_episodes=5, seed=0,
        hidden=(64, 64), vector_dim=32, lstm_hidden=32, burn_in=4, train_len=8, batch_size=16,
        buffer_size=10_000, torch_threads=1))
    train(cfg, tmp_path, progress=False)
    controller = PolicyController(load_policy(tmp_path))
    result, _ = evaluate(lambda s: controller, 10, 12345, progress=False, env_id=NO_VEL_ID)
    assert result["mean_return"] > -300, result
