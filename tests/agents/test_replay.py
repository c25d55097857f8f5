"""Replay storage: frames stored once as uint8, stacks rebuilt bit-exactly."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from flipper_rl.agents.obs import ObsSpec
from flipper_rl.agents.replay import ReplayBuffer
from flipper_rl.depth_codec import decode_depth, encode_depth


def _fill(env, buffer, steps, seed=0):
    """Run random actions; action[0] carries the transition id. Returns recorded transitions."""
    rng = np.random.default_rng(seed)
    records, obs = [], None
    for i in range(steps):
        if obs is None:
            obs, _ = env.reset(seed=int(rng.integers(1000)))
        action = np.array([i / 1e4, rng.uniform(-1, 1)], np.float32)
        next_obs, r, term, trunc, _ = env.step(action)
        buffer.add(obs, action, r, next_obs, term, trunc)
        records.append((obs, action, r, next_obs, term))
        obs = None if (term or trunc) else next_obs
    return records


def _check_batch(batch, records, stack_keys=("front_depth", "back_depth")):
    ids = np.rint(batch.actions[:, 0].numpy() * 1e4).astype(int)
    for j, i in enumerate(ids):
        obs, action, r, next_obs, term = records[i]
        for k in stack_keys:
            for got, want in ((batch.obs[k][j], obs[k]), (batch.next_obs[k][j], next_obs[k])):
                got = got.numpy()
                assert np.array_equal(encode_depth(got), encode_depth(want))
                assert np.array_equal(got, decode_depth(encode_depth(want)))  # bit-exact floats
        assert np.array_equal(batch.obs["imu"][j].numpy(), obs["imu"])
        assert np.array_equal(batch.next_obs["imu"][j].numpy(), next_obs["imu"])
        assert batch.rewards[j, 0].item() == np.float32(r)
        assert batch.terminated[j, 0].item() == float(term)
    return ids


@pytest.mark.parametrize("fmt", [torch.contiguous_format, torch.channels_last])
def test_stacks_bit_exact_across_episodes(stacking_env_cls, fmt):
    env = stacking_env_cls(episode_len=20, terminate_prob=0.05)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 1000, seed=1,
                          memory_format=fmt)
    records = _fill(env, buffer, 300)
    seen = set()
    for _ in range(10):
        batch = buffer.sample(64)
        assert batch.obs["front_depth"].is_contiguous(memory_format=fmt)
        seen.update(_check_batch(batch, records))
    assert len(seen) > 250  # sampling covered (nearly) everything
    # each frame stored once: one per step plus one per episode start
    episodes = 1 + sum(1 for rec in records[:-1] if rec[4]) + 300 // 20
    assert buffer._fcount <= 300 + episodes + 1


def test_wraparound_and_short_episodes_evict_oldest(stacking_env_cls):
    env = stacking_env_cls(episode_len=3, terminate_prob=0.3)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 50, seed=0,
                          frame_capacity=60)
    records = _fill(env, buffer, 400)
    assert 0 < len(buffer) <= 50
    ids = set()
    for _ in range(20):
        ids.update(_check_batch(buffer.sample(32), records))
    assert min(ids) >= 400 - 50  # only recent transitions survive


def test_non_stacking_sequences_are_stored_fresh(stacking_env_cls):
    """Reuse is verified: observations that do not shift are still reproduced exactly."""
    env = stacking_env_cls(episode_len=10)
    spec = ObsSpec.from_space(env.observation_space)
    buffer = ReplayBuffer(spec, 2, 100, seed=0)
    rng = np.random.default_rng(3)
    records = []
    for i in range(40):
        obs = {k: v.copy() for k, v in env.observation_space.sample().items()}
        nxt = {k: v.copy() for k, v in env.observation_space.sample().items()}
        a = np.array([i / 1e4, 0], np.float32)
        buffer.add(obs, a, float(rng.normal()), nxt, False, False)
        records.append((obs, a, buffer._rewards[i, 0], nxt, False))
    _check_batch(buffer.sample(64), records)


def test_vector_observations(stacking_env_cls):
    env = gym.make("Pendulum-v1")
    spec = ObsSpec.from_space(env.observation_space)
    buffer = ReplayBuffer(spec, 1, 500, seed=0)
    obs, _ = env.reset(seed=0)
    rows = []
    for i in range(300):
        a = np.array([i / 1e4], np.float32)
        nxt, r, term, trunc, _ = env.step(a * 0)
        buffer.add(obs, a, r, nxt, term, trunc)
        rows.append((obs, nxt))
        obs = nxt
    batch = buffer.sample(128)
    for j, i in enumerate(np.rint(batch.actions[:, 0].numpy() * 1e4).astype(int)):
        assert np.array_equal(batch.obs["obs"][j].numpy(), rows[i][0])
        assert np.array_equal(batch.next_obs["obs"][j].numpy(), rows[i][1])
    assert buffer.bytes_per_transition == (3 * 2 + 1 + 1 + 1) * 4


def test_flipper_sized_replay_fits_budget(stacking_env_cls):
    env = stacking_env_cls()
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 45000)
    assert buffer.nbytes <= 128e6
    assert buffer.bytes_per_transition < 2 * 4 * 34 * 34  # far below one uint8 stack pair


def test_state_dict_round_trip(stacking_env_cls):
    env = stacking_env_cls(episode_len=15)
    spec = ObsSpec.from_space(env.observation_space)
    a = ReplayBuffer(spec, 2, 200, seed=5)
    records = _fill(env, a, 120)
    b = ReplayBuffer(spec, 2, 200, seed=99)
    b.load_state_dict(a.state_dict())
    ba, bb = a.sample(32), b.sample(32)
    for k in ba.obs:
        assert torch.equal(ba.obs[k], bb.obs[k]) and torch.equal(ba.next_obs[k], bb.next_obs[k])
    assert torch.equal(ba.actions, bb.actions)
    _check_batch(bb, records)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(spec, 2, 300).load_state_dict(a.state_dict())


def test_empty_buffer_refuses_to_sample(stacking_env_cls):
    env = stacking_env_cls()
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 10).sample(4)


def test_real_flipper_env_stacks_bit_exact():
    """The simulator's own stacks (if the env is installed) are stored once per frame."""
    import flipper_rl

    if flipper_rl.__dict__.get("ENV_ID") not in gym.registry:
        pytest.skip("flipper env not registered")
    env = gym.make(flipper_rl.ENV_ID)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 500, seed=0)
    records = _fill(env, buffer, 160)
    episodes = 1 + sum(1 for rec in records[:-1] if rec[4]) + 160 // 150
    assert buffer._fcount <= 160 + episodes + 1  # frames shared, not re-stored
    for _ in range(4):
        _check_batch(buffer.sample(64), records)


def _rows(batch, rows):
    """The ``rows`` of ``batch`` as a smaller Batch (``rows``: an index array)."""
    idx = torch.as_tensor(rows)

    def pick(obs: dict) -> dict:
        return {k: v[idx] for k, v in obs.items()}

    return type(batch)(pick(batch.obs), batch.actions[idx], batch.rewards[idx], pick(batch.next_obs),
                       batch.terminated[idx])


# Episode schedule: (steps, ends terminated?); length-1 episodes, terminations and truncations mixed.
_EPISODES = [(1, True), (3, False), (1, False), (6, True), (2, True), (9, False), (1, True), (4, False),
             (1, True), (1, False), (7, True), (2, False), (5, True), (1, True), (3, True), (8, False)]


@pytest.mark.parametrize("capacity, frame_capacity", [(12, None), (12, 10), (7, 13), (20, 11)])
def test_every_live_transition_is_intact_after_every_add(stacking_env_cls, capacity, frame_capacity):
    """Through several wrap-arounds of both rings, no live transition points at an overwritten frame.

    After each ``add`` a large batch is sampled; every live transition must appear in it and
    equal what was added (a Python-side record of the last ``len(buffer)`` transitions).
    """
    env = stacking_env_cls(size=8)  # small frames: sampling big batches stays cheap
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, capacity, seed=0,
                          frame_capacity=frame_capacity)
    rng = np.random.default_rng(0)
    records = []
    for episode, (length, ends_terminated) in enumerate(_EPISODES * 3):
        obs, _ = env.reset(seed=episode)
        for t in range(length):
            action = np.array([len(records) / 1e4, rng.uniform(-1, 1)], np.float32)
            next_obs, reward, _, _, _ = env.step(action)
            last = t == length - 1
            terminated, truncated = last and ends_terminated, last and not ends_terminated
            buffer.add(obs, action, reward, next_obs, terminated, truncated)
            records.append((obs, action, reward, next_obs, terminated))
            obs = next_obs

            n = len(buffer)
            assert 1 <= n <= min(capacity, len(records))
            batch = buffer.sample(16 * n)  # misses a live transition with odds ~ n * exp(-16)
            ids = np.rint(batch.actions[:, 0].numpy() * 1e4).astype(int)
            assert set(ids) == set(range(len(records) - n, len(records))), "sampled = the live window"
            _, first = np.unique(ids, return_index=True)  # check each transition once
            _check_batch(_rows(batch, first), records)  # stacks, vectors, reward, terminated
            np.testing.assert_array_equal(batch.actions.numpy()[first], np.stack([records[i][1] for i in ids[first]]))
    assert len(records) > 4 * capacity, "the transition ring wrapped several times"
    assert buffer._fcount > 4 * buffer.frame_capacity, "the frame ring wrapped several times"
