"""Replay storage: frames stored once as uint8, stacks rebuilt bit-exactly."""

from __future__ import annotations

import warnings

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
    with pytest.raises(ValueError, match="^cannot sample from an empty replay buffer$"):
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


# --- capacities, eviction and checkpoints, each against numbers worked out by hand ----------------------

def _spec(**boxes):
    """ObsSpec of a Dict space of float Boxes with the given shapes (3-D shapes are frame stacks)."""
    return ObsSpec.from_space(gym.spaces.Dict({k: gym.spaces.Box(0.0, 4.5, s, np.float32) for k, s in boxes.items()}))


def _vector_transitions(buffer, count, start=0):
    """Add ``count`` Pendulum-shaped transitions whose action, reward and observations carry their index."""
    for i in range(start, start + count):
        obs = np.full(3, i, np.float32)
        buffer.add(obs, np.array([i / 1e4], np.float32), float(i), obs + 0.5, i % 7 == 0, False)


def test_capacity_one_and_the_refusals_name_the_limit(stacking_env_cls):
    spec = ObsSpec.from_space(gym.make("Pendulum-v1").observation_space)
    buffer = ReplayBuffer(spec, 1, 1)
    _vector_transitions(buffer, 3)
    assert len(buffer) == 1 and torch.all(buffer.sample(4).rewards == 2.0)  # only the latest
    with pytest.raises(ValueError, match="capacity must be >= 1, got 0"):
        ReplayBuffer(spec, 1, 0)
    with pytest.raises(ValueError, match=r"same length, got \[3, 4\]"):
        ReplayBuffer(_spec(front=(4, 8, 8), back=(3, 8, 8)), 2, 10)
    stacks = ObsSpec.from_space(stacking_env_cls(size=8).observation_space)
    with pytest.raises(ValueError, match="frame_capacity must be >= 10$"):
        ReplayBuffer(stacks, 2, 10, frame_capacity=9)
    assert ReplayBuffer(stacks, 2, 10, frame_capacity=10).frame_capacity == 10  # the least accepted


def test_default_frame_capacity_is_the_documented_formula(stacking_env_cls):
    spec = ObsSpec.from_space(stacking_env_cls(size=8).observation_space)
    assert ReplayBuffer(spec, 2, 1000).frame_capacity == 1000 + 1000 // 16 + 2 * 4 + 2
    vectors = ReplayBuffer(ObsSpec.from_space(gym.make("Pendulum-v1").observation_space), 1, 1000)
    assert vectors.frame_capacity == 0  # no frame ring without stacks (and checkpoints say so)


def test_sixteen_step_episodes_never_shorten_the_capacity(stacking_env_cls):
    env = stacking_env_cls(size=8, episode_len=16)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 64)
    records = _fill(env, buffer, 64 * 6)
    assert len(buffer) == 64, "the default frame ring holds a full transition ring of 16-step episodes"
    ids = _check_batch(buffer.sample(512), records)
    assert set(ids) == set(range(len(records) - 64, len(records)))


def test_vector_ring_keeps_exactly_the_latest_transitions():
    buffer = ReplayBuffer(ObsSpec.from_space(gym.make("Pendulum-v1").observation_space), 1, 10, seed=0)
    for n in range(1, 26):
        _vector_transitions(buffer, 1, start=n - 1)
        assert len(buffer) == min(n, 10)
        batch = buffer.sample(200)
        got = set(batch.rewards[:, 0].int().tolist())
        assert got == set(range(max(0, n - 10), n))
        np.testing.assert_array_equal(batch.obs["obs"][:, 0], batch.rewards[:, 0])
        np.testing.assert_array_equal(batch.next_obs["obs"][:, 0], batch.rewards[:, 0] + 0.5)
        np.testing.assert_array_equal(batch.terminated[:, 0], (batch.rewards[:, 0] % 7 == 0).float())


def test_stacked_transition_ring_keeps_exactly_capacity(stacking_env_cls):
    """With frames to spare, a full transition ring drops exactly one transition per add, the oldest."""
    env = stacking_env_cls(size=8, episode_len=1000)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 20, frame_capacity=200)
    obs, _ = env.reset(seed=0)
    records = []
    for i in range(45):
        action = np.array([i / 1e4, 0.0], np.float32)
        nxt, r, term, trunc, _ = env.step(action)
        buffer.add(obs, action, r, nxt, term, trunc)
        records.append((obs, action, r, nxt, term))
        obs = nxt
        assert len(buffer) == min(i + 1, 20)
    assert set(_check_batch(buffer.sample(400), records)) == set(range(25, 45))


def test_frame_ring_evicts_only_transitions_whose_frames_are_gone(stacking_env_cls):
    """One long episode: transition s (1-based) reads frames max(0, s - 4) .. s, one new frame each.

    With 20 frame slots, after 60 steps frames 41 .. 60 remain: transitions 45 .. 60 (16 of them)
    have all their frames, and nothing older may be kept or anything newer dropped.
    """
    env = stacking_env_cls(size=8, episode_len=1000)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 100, frame_capacity=20)
    records = _fill(env, buffer, 60)
    assert buffer.state_dict()["fcount"] == 61  # the reset frame once, then one frame per step
    assert len(buffer) == 16
    assert set(_check_batch(buffer.sample(400), records)) == set(range(44, 60))


def test_fresh_stacks_in_the_smallest_frame_ring_keep_the_latest_transition(stacking_env_cls):
    """Unrelated stacks push 2T = 8 frames per add into 2T + 2 = 10 slots: only the newest transition survives."""
    env = stacking_env_cls(size=8)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 5, seed=0, frame_capacity=10)
    records = []
    for i in range(12):
        obs, nxt = env.observation_space.sample(), env.observation_space.sample()
        action = np.array([i / 1e4, 0.0], np.float32)
        buffer.add(obs, action, float(i), nxt, False, False)
        records.append((obs, action, float(i), nxt, False))
        assert len(buffer) == 1
        assert set(_check_batch(buffer.sample(8), records)) == {i}


def test_repeated_frames_are_stored_once_and_never_confused(stacking_env_cls):
    env = stacking_env_cls(size=8)
    spec = ObsSpec.from_space(env.observation_space)
    buffer = ReplayBuffer(spec, 2, 10, seed=0)
    rng = np.random.default_rng(0)
    a, b = (rng.uniform(0.5, 4.5, (8, 8)).astype(np.float32) for _ in range(2))
    imu = np.zeros(6, np.float32)
    # a, a, b, b: two distinct frames; a, b, a, b: no frame equals its neighbour
    obs = {"front_depth": np.stack([a, a, b, b]), "back_depth": np.stack([a, a, b, b]), "imu": imu}
    nxt = {"front_depth": np.stack([a, b, a, b]), "back_depth": np.stack([b, a, b, a]), "imu": imu}
    buffer.add(obs, np.zeros(2, np.float32), 0.0, nxt, True, False)
    assert buffer.state_dict()["fcount"] == 2 + 4
    _check_batch(buffer.sample(4), [(obs, np.zeros(2), 0.0, nxt, True)])


def test_vector_keys_of_any_shape_are_stored_flat():
    spec = ObsSpec.from_space(gym.spaces.Dict({"m": gym.spaces.Box(-1.0, 1.0, (2, 3), np.float32)}))
    buffer = ReplayBuffer(spec, 1, 4)
    obs = {"m": np.arange(6, dtype=np.float32).reshape(2, 3)}
    buffer.add(obs, np.zeros(1, np.float32), 0.0, {"m": -obs["m"]}, False, False)
    batch = buffer.sample(2)
    np.testing.assert_array_equal(batch.obs["m"][0], np.arange(6))
    np.testing.assert_array_equal(batch.next_obs["m"][0], -np.arange(6))


def test_sampling_resizes_no_output_tensor(stacking_env_cls):
    """Every batch tensor is pre-allocated at its final shape: torch deprecates resizing ``out=`` tensors."""
    env = stacking_env_cls(size=8, proprio=True)
    for fmt in (torch.contiguous_format, torch.channels_last):
        buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 50, memory_format=fmt)
        _fill(env, buffer, 30)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            batch = buffer.sample(8)
        assert batch.actions.shape == (8, 2) and batch.rewards.shape == batch.terminated.shape == (8, 1)
        assert batch.obs["front_depth"].shape == (8, 4, 8, 8) and batch.obs["proprio"].shape == (8, 4)


def test_default_seed_is_zero(stacking_env_cls):
    spec = ObsSpec.from_space(gym.make("Pendulum-v1").observation_space)
    buffers = [ReplayBuffer(spec, 1, 100), ReplayBuffer(spec, 1, 100, seed=0), ReplayBuffer(spec, 1, 100, seed=1)]
    for buffer in buffers:
        _vector_transitions(buffer, 100)
    draws = [buffer.sample(32).rewards.clone() for buffer in buffers]
    assert torch.equal(draws[0], draws[1]) and not torch.equal(draws[0], draws[2])


def test_batches_reach_the_requested_device(stacking_env_cls):
    """A non-CPU buffer returns its batches on that device (``meta``: the transfer path without a GPU)."""
    env = stacking_env_cls(size=8)
    spec = ObsSpec.from_space(env.observation_space)
    cpu, meta = ReplayBuffer(spec, 2, 50), ReplayBuffer(spec, 2, 50, device="meta")
    _fill(env, cpu, 20)
    _fill(env, meta, 20)
    for buffer, device in ((cpu, "cpu"), (meta, "meta")):
        batch = buffer.sample(8)
        tensors = [*batch.obs.values(), batch.actions, batch.rewards, *batch.next_obs.values(), batch.terminated]
        assert {t.device.type for t in tensors} == {device}
        assert set(batch.obs) == set(batch.next_obs) == {"front_depth", "back_depth", "imu"}
        assert batch.obs["front_depth"].shape == batch.next_obs["front_depth"].shape == (8, 4, 8, 8)
        assert batch.actions.shape == (8, 2) and batch.rewards.shape == batch.terminated.shape == (8, 1)


def test_checkpoint_is_compact_and_keeps_dtypes(stacking_env_cls):
    env = stacking_env_cls(size=8, episode_len=1000)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 100, frame_capacity=200)
    _fill(env, buffer, 30)
    arrays = buffer.state_dict()["arrays"]
    assert len(arrays["frames/front_depth"]) == 31  # only frames stored so far, not the whole ring
    assert {len(arrays[k]) for k in arrays if not k.startswith("frames/")} == {30}
    assert arrays["frames/front_depth"].dtype == torch.uint8
    assert arrays["obs_ix"].dtype == arrays["next_ix"].dtype == torch.int32
    assert arrays["first_uid"].dtype == torch.int64
    assert arrays["vec/imu"].dtype == arrays["actions"].dtype == torch.float32


def test_full_buffer_restored_mid_episode_continues_like_the_original(stacking_env_cls):
    """A checkpoint of a wrapped buffer, taken mid-episode, goes on exactly as the buffer it came from."""
    env = stacking_env_cls(size=8, episode_len=40)
    spec = ObsSpec.from_space(env.observation_space)
    original = ReplayBuffer(spec, 2, 30, seed=3, frame_capacity=50)
    records = _fill(env, original, 75)  # wrapped both rings; the episode is still open
    assert original.state_dict()["open"]  # a frame tail in progress
    restored = ReplayBuffer(spec, 2, 30, seed=4, frame_capacity=50)
    restored.load_state_dict(original.state_dict())
    obs = records[-1][3]
    for i in range(75, 85):  # the same steps into both
        action = np.array([i / 1e4, 0.0], np.float32)
        nxt, r, term, trunc, _ = env.step(action)
        for buffer in (original, restored):
            buffer.add(obs, action, r, nxt, term, trunc)
        records.append((obs, action, r, nxt, term))
        obs = nxt
    a, b = original.state_dict(), restored.state_dict()
    counters = ("count", "start", "fcount", "open")
    assert {k: a[k] for k in counters} == {k: b[k] for k in counters}
    for name in a["arrays"]:
        assert torch.equal(a["arrays"][name], b["arrays"][name]), name
    _check_batch(restored.sample(64), records)


def test_checkpoints_of_another_layout_are_refused(stacking_env_cls):
    env = stacking_env_cls(size=8)
    buffer = ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, 20)
    _fill(env, buffer, 5)
    state = buffer.state_dict()
    with pytest.raises(ValueError, match=r"replay arrays mismatch: saved \[.*'vec/imu'.*\], this buffer \["):
        ReplayBuffer(_spec(front_depth=(4, 8, 8), back_depth=(4, 8, 8)), 2, 20).load_state_dict(state)
    other = ObsSpec.from_space(stacking_env_cls(size=9).observation_space)
    with pytest.raises(ValueError, match=r"replay array frames/\w+: saved shape \(6, 8, 8\) does not fit \(31, 9, 9\)"):
        ReplayBuffer(other, 2, 20).load_state_dict(state)


# --- the per-stream bookkeeping: defaults, episode ends and starts, checkpoints from before streams ------

def _stacked(stacking_env_cls, n_step=2, capacity=20):
    env = stacking_env_cls(episode_len=5)
    return env, ReplayBuffer(ObsSpec.from_space(env.observation_space), 2, capacity, n_step=n_step)


def _step(env, obs):
    nxt, r, term, trunc, _ = env.step(np.zeros(2, np.float32))
    return nxt, r, term, trunc


def test_the_n_step_setting_is_checked_and_gamma_and_stream_have_their_documented_defaults(stacking_env_cls):
    env, buf = _stacked(stacking_env_cls)
    with pytest.raises(ValueError, match=r"^replay n_step must be >= 1, got 0$"):
        ReplayBuffer(buf.spec, 2, 10, n_step=0)
    assert buf.gamma == 0.99
    obs, _ = env.reset(seed=0)
    nxt, r, *_ = _step(env, obs)
    buf.add(obs, np.zeros(2, np.float32), r, nxt, False, False)  # no stream named: stream 0
    state = buf.state_dict()
    assert state["last"] == {0: 0} and list(state["open"]) == [0]


def test_an_episode_end_closes_its_streams_tail_and_a_first_step_forgets_it(stacking_env_cls):
    env, buf = _stacked(stacking_env_cls)
    obs, _ = env.reset(seed=0)
    nxt, r, *_ = _step(env, obs)
    buf.add(obs, np.zeros(2, np.float32), r, nxt, False, False, stream=3, first=True)  # a fresh stream
    buf.add(nxt, np.zeros(2, np.float32), r, nxt, True, False, stream=3)  # ends the episode
    assert 3 not in buf.state_dict()["open"] and 3 not in buf.state_dict()["last"]
    # a first step on a stream whose episode is in progress: its frames are not reused from that episode
    grown = {}
    for first in (False, True):
        env, buf = _stacked(stacking_env_cls)
        obs, _ = env.reset(seed=1)
        nxt, r, *_ = _step(env, obs)
        buf.add(obs, np.zeros(2, np.float32), r, nxt, False, False, stream=5)
        frames = buf.state_dict()["fcount"]
        buf.add(nxt, np.zeros(2, np.float32), r, nxt, False, False, stream=5, first=first)
        grown[first] = buf.state_dict()["fcount"] - frames
        assert buf.state_dict()["last"] == {5: 1}
    assert grown[False] == 0 and grown[True] > 0  # continued: every frame shared; first: stored afresh


@pytest.mark.parametrize("tails", ["list", None])
def test_a_checkpoint_from_before_streams_loads_its_one_tail_as_stream_0(stacking_env_cls, tails):
    env, buf = _stacked(stacking_env_cls, n_step=1)
    obs, _ = env.reset(seed=0)
    nxt, r, *_ = _step(env, obs)
    buf.add(obs, np.zeros(2, np.float32), r, nxt, False, False)
    state = buf.state_dict()
    tail = state["open"][0]
    state["open"] = list(tail) if tails == "list" else None  # the one-env format: a list, or no tail
    del state["last"]  # it had no successor bookkeeping either
    other = _stacked(stacking_env_cls, n_step=1)[1]
    other.load_state_dict(state)
    assert other.state_dict()["open"] == ({0: list(tail)} if tails == "list" else {})
    assert other.state_dict()["last"] == {}
