"""n-step returns: replay windows (episode ends, the buffer head, wrap-around), the TD target, the agents.

A sampled transition t reads the steps t..t+m-1, m = min(n, steps to its episode's end, steps
stored): reward sum_k gamma^k r_{t+k}, next_obs and terminated of step t+m-1, discount gamma^m.
Truncated ends bootstrap (terminated 0), terminated ones do not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from state_compare import assert_state_equal

from flipper_rl.agents.algorithms import ddpg as ddpg_module
from flipper_rl.agents.algorithms import sac as sac_module
from flipper_rl.agents.algorithms import td3 as td3_module
from flipper_rl.agents.algorithms.ddpg import DDPG, DDPGConfig
from flipper_rl.agents.algorithms.sac import SAC, SACConfig
from flipper_rl.agents.algorithms.td3 import TD3, TD3Config
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.common import td_target
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.obs import BOX_KEY, ObsSpec
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.depth_codec import encode_depth

ID_SPACE = spaces.Box(-1e6, 1e6, (1,), np.float32)
"""obs = [t], next_obs = [-(t + 1)]: a sample names its first step, its next_obs its last."""


def _id_buffer(capacity, n, gamma, seed=0):
    return ReplayBuffer(ObsSpec.from_space(ID_SPACE), 1, capacity, seed=seed, n_step=n, gamma=gamma)


def _add(buffer, t, reward, terminated=False, truncated=False):
    buffer.add(np.array([t], np.float32), np.array([t / 1e4], np.float32), reward,
               np.array([-(t + 1)], np.float32), terminated, truncated)


def _by_id(batch, gamma=float("nan")):
    """{first step: (reward, last step, terminated, discount)} of a sampled batch (one-step: discount gamma)."""
    discount = torch.as_tensor(batch.discounts(gamma)).expand_as(batch.rewards)
    out = {}
    for obs, r, nxt, term, d in zip(batch.obs[BOX_KEY][:, 0].tolist(), batch.rewards[:, 0].tolist(),
                                    batch.next_obs[BOX_KEY][:, 0].tolist(), batch.terminated[:, 0].tolist(),
                                    discount[:, 0].tolist(), strict=True):
        out[int(obs)] = (r, int(-nxt) - 1, term, d)
    return out


def _reference(records, t, n, gamma):
    """Brute force: walk forward from t, stopping at n steps, the episode's end or the newest step."""
    reward, m = 0.0, 0
    for k in range(n):
        if t + k >= len(records):
            break
        r, _, ended = records[t + k]
        reward += gamma ** k * r
        m += 1
        if ended:
            break
    last = t + m - 1
    return reward, last, float(records[last][1]), gamma ** m


def _assert_matches(got, records, live, n, gamma):
    assert set(got) == set(live), "sampled = the live window"
    for t, (reward, last, term, discount) in got.items():
        want = _reference(records, t, n, gamma)
        assert last == want[1] and term == want[2], (t, (last, term), want)
        assert math.isclose(reward, want[0], rel_tol=1e-6, abs_tol=1e-6), (t, reward, want[0])
        assert math.isclose(discount, want[3], rel_tol=1e-6, abs_tol=1e-12), (t, discount, want[3])


def test_hand_computed_windows_with_termination_truncation_head_and_wrap():
    buffer = _id_buffer(capacity=8, n=3, gamma=0.5)
    # episode A: steps 0-1, terminated; B: 2-5, truncated; C: 6-7, still running
    ends = {1: (True, False), 5: (False, True)}
    for t in range(8):
        _add(buffer, t, float(t + 1), *ends.get(t, (False, False)))
    got = _by_id(buffer.sample(256))
    want = {  # t: (sum_k 0.5^k r_{t+k}, last step, terminated, 0.5^m)
        0: (1 + 0.5 * 2, 1, 1.0, 0.25),  # cut by the termination
        1: (2, 1, 1.0, 0.5),
        2: (3 + 0.5 * 4 + 0.25 * 5, 4, 0.0, 0.125),  # a full window
        3: (4 + 0.5 * 5 + 0.25 * 6, 5, 0.0, 0.125),  # ends on the truncation: still bootstraps
        4: (5 + 0.5 * 6, 5, 0.0, 0.25),  # cut by the truncation: bootstraps with 0.5^2
        5: (6, 5, 0.0, 0.5),
        6: (7 + 0.5 * 8, 7, 0.0, 0.25),  # the head: only two steps stored yet
        7: (8, 7, 0.0, 0.5),
    }
    assert got == want
    for t in range(8, 11):  # C goes on; steps 0-2 are overwritten
        _add(buffer, t, float(t + 1))
    got = _by_id(buffer.sample(256))
    assert set(got) == set(range(3, 11))
    assert got[6] == (7 + 0.5 * 8 + 0.25 * 9, 8, 0.0, 0.125)  # the window now complete
    assert got[3] == want[3] and got[10] == (11, 10, 0.0, 0.5)


_EPISODE = st.tuples(st.integers(1, 7), st.sampled_from(["terminated", "truncated"]))


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(capacity=st.integers(1, 12), n=st.integers(1, 6), gamma=st.sampled_from([0.0, 0.5, 0.9, 1.0]),
       episodes=st.lists(_EPISODE, min_size=1, max_size=12), open_tail=st.integers(0, 5))
def test_windows_match_a_brute_force_reference_through_wrap_arounds(capacity, n, gamma, episodes, open_tail):
    """After every add, every live transition (sampled ~16 times each) equals the brute-force window."""
    buffer = _id_buffer(capacity, n, gamma)
    rng = np.random.default_rng(capacity * 100 + n)
    records = []  # (reward, terminated, ended) per step ever added
    schedule = [(length, end) for length, end in episodes] + ([(open_tail, "open")] if open_tail else [])
    for length, end in schedule:
        for k in range(length):
            last = k == length - 1
            term, trunc = last and end == "terminated", last and end == "truncated"
            reward = float(np.float32(rng.normal()))
            _add(buffer, len(records), reward, term, trunc)
            records.append((reward, term, term or trunc))
            size = min(len(records), capacity)
            got = _by_id(buffer.sample(16 * size), gamma)
            _assert_matches(got, records, range(len(records) - size, len(records)), n, gamma)
    if n == 1:
        assert buffer.sample(4).discount is None


@pytest.mark.parametrize(("capacity", "frame_capacity", "n"), [(12, None, 3), (12, 10, 4), (7, 13, 2), (20, 11, 5)])
def test_stacked_frames_of_the_window_end_are_read_back_bit_exactly(stacking_env_cls, capacity, frame_capacity, n):
    """Frame-once storage with early eviction by frame age: next_obs stacks are step t+m-1's, never evicted ones."""
    env = stacking_env_cls(size=8)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, capacity, seed=0,
                          frame_capacity=frame_capacity, n_step=n, gamma=0.9)
    rng = np.random.default_rng(0)
    schedule = [(1, True), (3, False), (6, True), (2, True), (9, False), (1, False), (7, True), (5, False)] * 3
    records, steps = [], []
    for episode, (length, ends_terminated) in enumerate(schedule):
        obs, _ = env.reset(seed=episode)
        for k in range(length):
            action = np.array([len(records) / 1e4, rng.uniform(-1, 1)], np.float32)
            next_obs, reward, _, _, _ = env.step(action)
            last = k == length - 1
            term, trunc = last and ends_terminated, last and not ends_terminated
            buffer.add(obs, action, reward, next_obs, term, trunc)
            records.append((float(np.float32(reward)), term, term or trunc))
            steps.append((obs, next_obs))
            obs = next_obs
            batch = buffer.sample(16 * len(buffer))
            ids = np.rint(batch.actions[:, 0].numpy() * 1e4).astype(int)
            assert set(ids) == set(range(len(records) - len(buffer), len(records)))
            for j in np.unique(ids, return_index=True)[1]:
                t = int(ids[j])
                reward_sum, last_step, terminated, discount = _reference(records, t, n, 0.9)
                for key in ("front_depth", "back_depth"):
                    assert np.array_equal(encode_depth(batch.obs[key][j].numpy()), encode_depth(steps[t][0][key]))
                    assert np.array_equal(encode_depth(batch.next_obs[key][j].numpy()),
                                          encode_depth(steps[last_step][1][key]))
                assert np.array_equal(batch.next_obs["imu"][j].numpy(), steps[last_step][1]["imu"])
                assert batch.terminated[j, 0].item() == float(terminated)
                assert batch.rewards[j, 0].item() == pytest.approx(reward_sum, rel=1e-6, abs=1e-6)
                assert batch.discount[j, 0].item() == pytest.approx(discount, rel=1e-6)
    assert len(records) > 4 * capacity


def test_one_step_batches_are_the_old_ones():
    """n_step=1: one-step rewards, no discount tensor, no extra stored array, the same sample stream."""
    records = [(float(np.float32(0.1 * t)), t % 5 == 4, t % 5 == 4 or t % 7 == 6) for t in range(30)]
    one, three = _id_buffer(20, 1, 0.9, seed=3), _id_buffer(20, 3, 0.9, seed=3)
    for t, (r, term, ended) in enumerate(records):
        for buffer in (one, three):
            _add(buffer, t, r, term, ended and not term)
    a, b = one.sample(64), three.sample(64)
    assert a.discount is None and a.discounts(0.9) == 0.9
    assert torch.equal(a.obs[BOX_KEY], b.obs[BOX_KEY])  # the same transitions drawn
    for t, (reward, last, term, _) in _by_id(a).items():
        assert (reward, last, term) == (records[t][0], t, float(records[t][1]))
    assert "succ" not in one.state_dict()["arrays"] and "succ" in three.state_dict()["arrays"]
    assert one.nbytes == 20 * (1 + 1 + 1 + 1 + 1) * 4  # obs, next_obs, action, reward, terminated


def test_single_step_episodes_give_one_step_samples_with_gamma_as_discount():
    one, three = _id_buffer(10, 1, 0.9, seed=1), _id_buffer(10, 3, 0.9, seed=1)
    for t in range(15):
        for buffer in (one, three):
            _add(buffer, t, float(np.float32(0.3 * t - 1)), terminated=t % 2 == 0, truncated=t % 2 == 1)
    a, b = one.sample(32), three.sample(32)
    for name in ("actions", "rewards", "terminated"):
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    assert torch.equal(a.next_obs[BOX_KEY], b.next_obs[BOX_KEY])
    assert torch.equal(b.discount, torch.full((32, 1), 0.9))


def test_state_dict_round_trip_keeps_episode_ends():
    a = _id_buffer(16, 4, 0.8, seed=2)
    for t in range(40):
        _add(a, t, float(t), terminated=t % 9 == 8, truncated=t % 6 == 5)
    b = _id_buffer(16, 4, 0.8, seed=7)
    b.load_state_dict(a.state_dict())
    x, y = a.sample(64), b.sample(64)
    for name in ("rewards", "terminated", "discount"):
        assert torch.equal(getattr(x, name), getattr(y, name)), name
    assert torch.equal(x.next_obs[BOX_KEY], y.next_obs[BOX_KEY])
    with pytest.raises(ValueError, match="replay arrays mismatch"):  # a one-step checkpoint lacks the episode ends
        _id_buffer(16, 1, 0.8).load_state_dict(a.state_dict())


def test_td_target_of_a_three_step_batch():
    buffer = _id_buffer(capacity=8, n=3, gamma=0.9)
    # steps 0-2 truncated at 2; 3-4 terminated at 4; 5-7 running
    for t, (term, trunc) in enumerate([(0, 0), (0, 0), (0, 1), (0, 0), (1, 0), (0, 0), (0, 0), (0, 0)]):
        _add(buffer, t, 1.0, bool(term), bool(trunc))
    batch = buffer.sample(128)
    next_q = 10.0 - batch.next_obs[BOX_KEY]  # Q'(next_obs of step l) = 11 + l: each window end its own value
    y = td_target(batch.rewards, batch.terminated, next_q, batch.discounts(0.9))
    want = {
        0: 1 + 0.9 + 0.81 + 0.729 * 13,  # three steps, bootstrap from step 2's next_obs (the truncation)
        1: 1 + 0.9 + 0.81 * 13,
        2: 1 + 0.9 * 13,
        3: 1 + 0.9,  # terminated at step 4: no bootstrap
        4: 1.0,
        5: 1 + 0.9 + 0.81 + 0.729 * 18,
        6: 1 + 0.9 + 0.81 * 18,  # the head: two steps stored
        7: 1 + 0.9 * 18,
    }
    got = {int(t): float(v) for t, v in zip(batch.obs[BOX_KEY][:, 0], y[:, 0], strict=True)}
    assert set(got) == set(want)
    for t, v in want.items():
        assert got[t] == pytest.approx(v, rel=1e-6), t


# --- the agents -------------------------------------------------------------------------------------

OBS_SPACE = spaces.Box(-1.0, 1.0, (3,), np.float32)
ACTION_SPACE = spaces.Box(-1.0, 1.0, (2,), np.float32)
NET = NetConfig(hidden=(32, 32), vector_dim=16)
AGENTS = {
    "ddpg": (ddpg_module, lambda **kw: DDPG(DDPGConfig(network=NET, **kw), *_args())),
    "td3": (td3_module, lambda **kw: TD3(TD3Config(network=NET, **kw), *_args())),
    "sac": (sac_module, lambda **kw: SAC(SACConfig(network=NET, **kw), *_args())),
}


def _args():
    torch.manual_seed(0)
    return ObsSpec.from_space(OBS_SPACE), ACTION_SPACE, np.random.SeedSequence(0)


def _nstep_batch(n: int = 128) -> Batch:
    """A fixed three-step-like batch: discounted reward sums and per-sample discounts gamma^m, m in 1..3."""
    g = torch.Generator().manual_seed(1)
    obs = torch.rand(n, 3, generator=g) * 2 - 1
    actions = torch.rand(n, 2, generator=g) * 2 - 1
    rewards = 1.0 + obs[:, :1] - (actions[:, :1] - 0.5 * obs[:, 1:2]) ** 2 - (actions[:, 1:] + 0.3) ** 2
    next_obs = (obs + 0.3 * torch.randn(n, 3, generator=g)).clamp(-1, 1)
    terminated = (torch.rand(n, 1, generator=g) < 0.2).float()
    m = torch.randint(1, 4, (n, 1), generator=g)
    return Batch({BOX_KEY: obs}, actions, 1.5 * rewards, {BOX_KEY: next_obs}, terminated, 0.5 ** m.float())


@pytest.mark.parametrize("algo", list(AGENTS))
def test_agents_take_n_step_and_their_critic_loss_falls(algo):
    agent = AGENTS[algo][1](n_step=3, critic_lr=3e-3, gamma=0.5)
    assert agent.buffer.n_step == 3 and agent.buffer.gamma == 0.5
    batch = _nstep_batch()
    losses = [float(agent.gradient_step(batch)["critic_loss"]) for _ in range(50)]
    assert losses[-1] < 0.5 * losses[0], losses[::10]


@pytest.mark.parametrize("algo", list(AGENTS))
def test_agents_bootstrap_with_the_per_sample_discount(algo, monkeypatch):
    module, make = AGENTS[algo]
    seen = []
    real = module.td_target

    def spy(rewards, terminated, next_q, gamma):
        seen.append(gamma)
        return real(rewards, terminated, next_q, gamma)

    monkeypatch.setattr(module, "td_target", spy)
    agent = make(n_step=3, gamma=0.5)
    batch = _nstep_batch()
    agent.gradient_step(batch)
    assert seen[-1] is batch.discount
    agent.gradient_step(Batch(batch.obs, batch.actions, batch.rewards, batch.next_obs, batch.terminated))
    assert seen[-1] == 0.5  # a one-step batch: the config's gamma


def test_n_step_is_validated_by_name():
    for cls in (DDPGConfig, TD3Config, SACConfig):
        assert cls().n_step == 1 and cls(n_step=100).n_step == 100
        for bad in (0, 101, 2.5):
            with pytest.raises(ValueError, match="n_step"):
                cls(n_step=bad)


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_a_three_step_pendulum_run_ends_with_finite_metrics(tmp_path, algo):
    from flipper_rl.training.config import make_config
    from flipper_rl.training.logger import read_metrics
    from flipper_rl.training.run import train

    cfg = make_config(None, algo, overrides=dict(
        env_id="Pendulum-v1", max_episode_steps=40, total_steps=150, learning_starts=50, eval_every=150,
        eval_episodes=1, checkpoint_every=150, log_every=50, hidden=(16, 16), vector_dim=8, buffer_size=500,
        batch_size=32, torch_threads=1, n_step=3))
    assert cfg.agent.n_step == 3
    summary = train(cfg, tmp_path, progress=False)
    assert summary["steps"] == 150 and summary["updates"] == 150 - 50 + 1
    metrics = read_metrics(tmp_path)
    for key in ("train/critic_loss", "train/q_mean", "eval/return"):
        assert np.all(np.isfinite(metrics[key][1])), key


def test_a_three_step_run_resumes_bit_exactly(tmp_path):
    """The successor links travel in the checkpoint: a resumed n-step run equals an uninterrupted one."""
    from flipper_rl.storage import load_checkpoint
    from flipper_rl.training.config import make_config
    from flipper_rl.training.run import train

    def cfg(total):
        return make_config(None, "sac", overrides=dict(
            env_id="Pendulum-v1", max_episode_steps=40, total_steps=total, learning_starts=50, eval_every=80,
            eval_episodes=1, checkpoint_every=80, log_every=40, hidden=(16, 16), vector_dim=8, buffer_size=500,
            batch_size=32, torch_threads=1, n_step=3))

    straight, split = tmp_path / "straight", tmp_path / "split"
    train(cfg(160), straight, progress=False)
    train(cfg(80), split, progress=False)  # split at an episode end, as the one-step resume tests
    train(cfg(160), split, resume=True, progress=False)
    a, b = (load_checkpoint(run / "last.pt", require=("agent",)) for run in (split, straight))
    assert "succ" in a["agent"]["replay"]["arrays"]
    assert_state_equal(a["agent"], b["agent"], "agent")
