"""DAgger with a recurrent student: it learns what only a memory can tell, its memory runs whoever acts,
its dataset holds the expert's labels, its refusals, and a run through the skeleton that resumes and
deploys as a recurrent policy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from flipper_rl.agents.algorithms.dagger import DAgger, DAggerConfig
from flipper_rl.agents.algorithms.rdagger import RDAgger, RDAggerConfig
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.actor import load_policy
from flipper_rl.agents.policies.recurrent import RecurrentPolicy, newest_frames
from flipper_rl.agents.protocol import Transition
from flipper_rl.training.config import make_config
from flipper_rl.training.run import train

NET = NetConfig(hidden=(32, 32), vector_dim=16, critic_depth=False)
EPISODE = 8


class CueEnv(gym.Env):
    """A cue of +-1 shown at the first step only, then zeros; the time as a second entry. The expert's
    action is the cue at every step: only a student that remembers the first step can copy it."""

    observation_space = spaces.Dict({"obs": spaces.Box(-1.0, 1.0, (2,), np.float32)})
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.cue = 0, float(self.np_random.choice([-1.0, 1.0]))
        return self._obs(), {}

    def _obs(self):
        return {"obs": np.array([self.cue if self.t == 0 else 0.0, self.t / EPISODE], np.float32)}

    def step(self, action):
        self.t += 1
        return self._obs(), 0.0, False, self.t >= EPISODE, {}


class CueExpert:
    def reset(self, seed=None):
        pass

    def act(self, obs, env):
        return np.array([0.5 * env.cue, -0.5 * env.cue], np.float32)


def _agent(cls=RDAgger, **overrides):
    torch.manual_seed(0)
    env = CueEnv()
    base = dict(network=NET, beta_decay=1.0, action_noise_std=0.0, standard_fraction=0.0, capacity=2000,
                batch_size=16, lr=3e-3)
    if cls is RDAgger:
        base |= dict(lstm_hidden=16, burn_in=EPISODE, train_len=EPISODE)  # every window sees its cue
        config = RDAggerConfig(**(base | overrides))
    else:
        config = DAggerConfig(**(base | overrides))
    return cls(config, ObsSpec.from_space(env.observation_space), env.action_space, np.random.SeedSequence(0),
               env_id="CueEnv", expert=CueExpert()), env


def _collect(agent, env, episodes, seed=0):
    executed = []
    for e in range(episodes):
        agent.begin_episode()
        obs, _ = env.reset(seed=seed + e)
        done = False
        while not done:
            action = agent.act(obs, env)
            nxt, r, term, trunc, info = env.step(action)
            done = term or trunc
            agent.observe(Transition(obs, action, r, nxt, term, trunc, info))
            executed.append(action)
            obs = nxt
    return np.array(executed)


def test_the_recurrent_student_learns_what_only_a_memory_tells_and_the_feed_forward_one_cannot():
    losses = {}
    for cls in (RDAgger, DAgger):
        agent, env = _agent(cls)
        _collect(agent, env, 60)
        for _ in range(60):
            loss = agent.fit_epoch()
        losses[cls] = loss
    assert losses[RDAgger] < 0.01
    # without memory the best is the label at step 0 and 0 after it: a mean square of 7/8 x 0.25 per entry
    assert losses[DAgger] > 0.15
    agent, env = _agent(RDAgger)
    _collect(agent, env, 60)
    for _ in range(60):
        agent.fit_epoch()
    policy = agent.policy()
    for seed in (100, 101, 102, 103):  # the deployed policy too, on episodes it never saw
        policy.reset()
        obs, _ = env.reset(seed=seed)
        for _ in range(EPISODE - 1):
            action = policy(obs)
            obs, *_ = env.step(action)
        assert np.sign(action[0]) == env.cue and np.sign(action[1]) == -env.cue


def test_the_students_memory_runs_while_the_expert_acts_and_the_labels_are_stored():
    agent, env = _agent(RDAgger, action_noise_std=0.3)
    assert agent.beta == 1.0  # the expert acts at every step of round 0
    agent.begin_episode()
    obs, _ = env.reset(seed=3)
    state, observations = None, []
    for _ in range(5):
        observations.append(obs)
        action = agent.act(obs, env)
        nxt, r, term, trunc, info = env.step(action)
        agent.observe(Transition(obs, action, r, nxt, term, trunc, info))
        obs = nxt
        assert not np.allclose(action, [0.5 * env.cue, -0.5 * env.cue])  # noisy execution
    with torch.no_grad():
        for o in observations:
            _, state = agent.actor(obs_to_tensors(agent.actor.spec, newest_frames(agent.spec, o)), state)
    assert torch.equal(agent.memory[0], state[0]) and torch.equal(agent.memory[1], state[1])
    stored = agent.dataset._actions[agent.dataset._valid]
    assert np.array_equal(stored, np.tile([0.5 * env.cue, -0.5 * env.cue], (5, 1)).astype(np.float32))
    agent.begin_episode()
    assert agent.memory is None


@pytest.mark.parametrize(("overrides", "match"), [
    ({"aux_privileged_weight": 1.0}, "aux_privileged_weight"),
    ({"capacity": 10, "burn_in": 4, "train_len": 8}, "capacity=10"),
    ({"lstm_hidden": 0}, "lstm_hidden"),
])
def test_bad_rdagger_configs_are_refused_by_name(overrides, match):
    with pytest.raises(ValueError, match=match):
        RDAggerConfig(**overrides)


def test_an_rdagger_run_resumes_and_deploys_as_a_recurrent_policy(tmp_path):
    sets = ["iterations=1", "episodes_per_iteration=1", "epochs_per_iteration=1", "eval_episodes=1",
            "lstm_hidden=8", "train_len=4", "burn_in=2", "capacity=5000"]
    from flipper_rl.training.presets import PRESETS

    overrides = dict(PRESETS["climb"][1])  # the feed-forward DAgger preset's stairs env and loop
    cfg = make_config(algo="rdagger", overrides=overrides, sets=sets)
    first = train(cfg, tmp_path / "run", progress=False)
    assert first["episodes"] == 1
    second = train(make_config(algo="rdagger", overrides=overrides, sets=[*sets, "iterations=2"]), tmp_path / "run",
                   resume=True, progress=False)
    assert second["episodes"] == 2 and second["steps"] > first["steps"]
    policy = load_policy(tmp_path / "run" / "last.pt")
    assert isinstance(policy, RecurrentPolicy) and policy.algo == "rdagger"
