"""Several envs feeding one replay: each transition continues its own env's episode.

A vectorised run adds env 0's step, env 1's step, env 0's next step, ... The replay must link
each step to its env's next one: for n-step windows (which otherwise sum rewards across envs and
bootstrap from the other env's observation) and for the frame-once storage (which otherwise
finds no shared frames and stores every stack whole, evicting transitions ~4x early).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from gymnasium import spaces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flipper_rl.agents.obs import BOX_KEY, ObsSpec
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.depth_codec import encode_depth
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.run import train

ID_SPACE = spaces.Box(-1e6, 1e6, (1,), np.float32)
"""obs = [id], next_obs = [-(id + 1)]: a sample names its first step, its next_obs its last."""


def _id_buffer(capacity, n, gamma, seed=0):
    return ReplayBuffer(ObsSpec.from_space(ID_SPACE), 1, capacity, seed=seed, n_step=n, gamma=gamma)


def _sampled(buffer, gamma):
    """{first id: (reward, last id, terminated, discount)} over a large sample."""
    batch = buffer.sample(32 * len(buffer))
    discount = torch.as_tensor(batch.discounts(gamma)).expand_as(batch.rewards)
    return {int(o): (r, int(-x) - 1, term, d) for o, r, x, term, d in zip(
        batch.obs[BOX_KEY][:, 0].tolist(), batch.rewards[:, 0].tolist(), batch.next_obs[BOX_KEY][:, 0].tolist(),
        batch.terminated[:, 0].tolist(), discount[:, 0].tolist(), strict=True)}


def _reference(records, t, n, gamma):
    """Walk t's own stream forward: n steps, its episode's end, or its newest step."""
    stream = records[t][0]
    later = [i for i in range(t, len(records)) if records[i][0] == stream]
    reward, last = 0.0, t
    for k, i in enumerate(later[:n]):
        reward += gamma ** k * records[i][1]
        last = i
        if records[i][3]:
            break
    m = later.index(last) + 1
    return reward, last, float(records[last][2]), gamma ** m


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(capacity=st.integers(2, 14), n=st.integers(2, 5), gamma=st.sampled_from([0.5, 0.9, 1.0]),
       order=st.lists(st.tuples(st.integers(0, 2), st.integers(0, 9)), min_size=1, max_size=45))
def test_interleaved_windows_follow_each_envs_own_episode(capacity, n, gamma, order):
    """Up to three envs in any interleaving, episodes ending at random (terminated or truncated),
    through wrap-arounds: after every add, every live transition's window is its own env's."""
    buffer = _id_buffer(capacity, n, gamma)
    records = []  # (stream, reward, terminated, ended) per id
    for stream, end in order:
        t = len(records)
        term, trunc = end == 0, end == 1
        reward = float(np.float32(0.25 * t - 3))
        buffer.add(np.array([t], np.float32), np.zeros(1, np.float32), reward, np.array([-(t + 1)], np.float32),
                   term, trunc, stream=stream)
        records.append((stream, reward, term, term or trunc))
        got = _sampled(buffer, gamma)
        assert set(got) == set(range(max(0, len(records) - capacity), len(records)))
        for first, (reward_sum, last, terminated, discount) in got.items():
            want = _reference(records, first, n, gamma)
            assert (last, terminated) == (want[1], want[2]), (first, last, want)
            assert math.isclose(reward_sum, want[0], rel_tol=1e-6, abs_tol=1e-6)
            assert math.isclose(discount, want[3], rel_tol=1e-6)


def test_two_interleaved_envs_store_each_frame_once_and_read_back_exactly(stacking_env_cls):
    def fill(interleave: bool):
        envs = [stacking_env_cls(size=8, episode_len=100, terminate_prob=0.0) for _ in range(2)]  # no episode ends
        buffer = ReplayBuffer(ObsSpec.from_space(envs[0].observation_space), 2, 400, seed=0, n_step=3, gamma=0.9)
        obs = [env.reset(seed=i)[0] for i, env in enumerate(envs)]
        steps = []
        plan = [(k % 2, k // 2) for k in range(120)] if interleave else [(k // 60, k % 60) for k in range(120)]
        for i, _ in plan:
            action = np.array([len(steps) / 1e4, 0.0], np.float32)
            nxt, reward, term, trunc, _ = envs[i].step(action)
            buffer.add(obs[i], action, reward, nxt, term, trunc, stream=i)
            steps.append((i, obs[i], nxt))
            obs[i] = nxt
        return buffer, steps

    sequential, _ = fill(interleave=False)
    buffer, steps = fill(interleave=True)
    assert buffer._fcount == sequential._fcount  # the same frames stored as one env after the other
    batch = buffer.sample(1000)
    ids = np.rint(batch.actions[:, 0].numpy() * 1e4).astype(int)
    for j in np.unique(ids, return_index=True)[1]:
        t = int(ids[j])
        env_i, obs, _ = steps[t]
        later = [k for k in range(t, len(steps)) if steps[k][0] == env_i][:3]
        for key in ("front_depth", "back_depth"):
            assert np.array_equal(encode_depth(batch.obs[key][j].numpy()), encode_depth(obs[key]))
            assert np.array_equal(encode_depth(batch.next_obs[key][j].numpy()), encode_depth(steps[later[-1]][2][key]))


def test_a_checkpoint_with_episode_end_flags_loads_as_one_stream():
    """Checkpoints from before the links kept ``ended`` flags (one env): they load with the links
    one env would have made, through a wrap-around."""
    buffer = _id_buffer(capacity=10, n=3, gamma=0.9)
    records = [(t % 7 == 6, t % 5 == 4) for t in range(23)]  # (terminated, truncated)
    for t, (term, trunc) in enumerate(records):
        buffer.add(np.array([t], np.float32), np.zeros(1, np.float32), float(t), np.array([-(t + 1)], np.float32),
                   term, trunc)
    state = buffer.state_dict()
    rows = len(state["arrays"]["succ"])
    ended = np.zeros((rows, 1), np.uint8)
    for t in range(state["start"], state["count"]):
        ended[t % 10, 0] = any(records[t])
    old = {**state, "arrays": {**{k: v for k, v in state["arrays"].items() if k != "succ"},
                               "ended": torch.from_numpy(ended)}}
    restored = _id_buffer(capacity=10, n=3, gamma=0.9)
    restored.load_state_dict(old)
    assert np.array_equal(restored._succ, buffer._succ)
    assert _sampled(restored, 0.9) == _sampled(buffer, 0.9)


def test_a_two_env_run_links_each_step_to_its_own_envs_next(tmp_path, synth_config):
    # equal episodes, no early terminations: the vector collector adds env 0, env 1, env 0, ...
    cfg = synth_config(num_envs=2, total_steps=120, n_step=3, env_kwargs={"episode_len": 30, "terminate_prob": 0.0})
    train(cfg, tmp_path, progress=False)
    replay = load_checkpoint(tmp_path / "last.pt", require=("agent",))["agent"]["replay"]
    succ = replay["arrays"]["succ"].numpy()[:, 0]
    ids = np.arange(replay["start"], replay["count"])
    linked = succ[ids % len(succ)] >= 0
    assert linked.sum() > 100 and np.all(succ[ids[linked] % len(succ)] == ids[linked] + 2)
    assert (~linked).sum() == 4  # 2 episode ends per env (the newest steps are the second ones)


def test_a_first_step_cuts_the_streams_episode_in_progress():
    """A checkpoint taken mid-episode keeps the episode open (it goes on); a vectorised run that
    resumes restarts its envs' episodes instead, and their first steps must not continue the cut ones."""
    def add(buffer, t, first=False):
        buffer.add(np.array([t], np.float32), np.zeros(1, np.float32), float(t + 1),
                   np.array([-(t + 1)], np.float32), False, False, stream=0, first=first)

    buffer = _id_buffer(capacity=8, n=3, gamma=0.5)
    add(buffer, 0)
    add(buffer, 1)
    for first, window_of_1 in ((False, (2 + 0.5 * 3, 2, 0.0, 0.25)), (True, (2.0, 1, 0.0, 0.5))):
        restored = _id_buffer(capacity=8, n=3, gamma=0.5)
        restored.load_state_dict(buffer.state_dict())
        add(restored, 2, first=first)
        got = _sampled(restored, 0.5)
        assert got[1] == window_of_1 and got[2] == (3.0, 2, 0.0, 0.5)


def _links_join_each_step_to_its_next_observation(replay) -> int:
    """Every link t -> s joins a step to the step whose observation is t's next observation
    (frame slots and vector entries equal); returns the number of links."""
    arrays = {k: v.numpy() for k, v in replay["arrays"].items()}
    succ = arrays["succ"][:, 0]
    ids = np.arange(replay["start"], replay["count"])
    slots = ids % len(succ)
    linked = slots[succ[slots] >= 0]
    nxt = succ[linked] % len(succ)
    assert np.array_equal(arrays["next_ix"][linked], arrays["obs_ix"][nxt])
    for key in (k[len("vec/"):] for k in arrays if k.startswith("vec/")):
        assert np.array_equal(arrays[f"next_vec/{key}"][linked], arrays[f"vec/{key}"][nxt])
    return len(linked)


def test_a_resumed_two_env_run_does_not_link_across_the_restarted_episodes(tmp_path, synth_config):
    def cfg(total):
        return synth_config(num_envs=2, total_steps=total, n_step=3, checkpoint_every=20,
                            env_kwargs={"episode_len": 30, "terminate_prob": 0.05})

    train(cfg(100), tmp_path, progress=False)
    cut = load_checkpoint(tmp_path / "last.pt", require=("agent",))["agent"]["replay"]
    assert cut["last"], "the checkpoint should hold an episode in progress for this test to mean anything"
    train(cfg(200), tmp_path, resume=True, progress=False)
    replay = load_checkpoint(tmp_path / "last.pt", require=("agent",))["agent"]["replay"]
    assert _links_join_each_step_to_its_next_observation(replay) > 150
    for stream, last in cut["last"].items():  # the cut episodes' last steps lead nowhere
        assert replay["arrays"]["succ"][last % len(replay["arrays"]["succ"]), 0] == -1, stream
