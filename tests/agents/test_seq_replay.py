"""Sequence replay: every sampled window is a true piece of history, across many wrap-arounds.

Each observation carries its row id, episode and step (in the IMU vector, and the row id in the
newest depth frame's code), so a window can be checked against the ground truth: the train steps
that count are consecutive steps of one episode with their own actions, rewards and next
observations; the mask stops exactly at the episode's last stored transition; the memory is
zeroed exactly at episode starts, at the window's first row and at the oldest row kept; and no
row that reaches a counted output was overwritten.
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flipper_rl.agents.obs import ObsSpec, obs_to_tensors
from flipper_rl.agents.policies.recurrent import newest_frames, step_spec
from flipper_rl.agents.seq_replay import SequenceReplay
from flipper_rl.depth_codec import DEPTH_STEP_M

SIZE = 5
SPACE = spaces.Dict({"front_depth": spaces.Box(0.0, 4.5, (4, SIZE, SIZE), np.float32),
                     "imu": spaces.Box(-1e6, 1e6, (3,), np.float32),
                     "privileged": spaces.Box(-1e6, 1e6, (1,), np.float32)})
SPEC = ObsSpec.from_space(SPACE)


def _obs(uid: int, ep: int, t: int) -> dict[str, np.ndarray]:
    depth = np.random.default_rng(uid).uniform(0.5, 4.5, (4, SIZE, SIZE)).astype(np.float32)
    depth[-1] = (uid % 250 + 1) * DEPTH_STEP_M  # the newest frame's code names the row
    return {"front_depth": depth, "imu": np.array([ep, t, uid], np.float32),
            "privileged": np.array([uid], np.float32)}


class Feeder:
    """Feeds episodes to a buffer, keeping the truth: per episode its stored transitions and end."""

    def __init__(self, buffer: SequenceReplay) -> None:
        self.buffer, self.uid, self.ep = buffer, 0, 0
        self.length: dict[int, int] = {}
        self.terminated: dict[int, bool] = {}

    def episode(self, steps: int, terminated: bool, check=None) -> None:
        obs = _obs(self.uid, self.ep, 0)
        self.length[self.ep] = 0
        for t in range(steps):
            self.uid += 1
            nxt = _obs(self.uid, self.ep, t + 1)
            last = t == steps - 1
            self.buffer.add(obs, np.array([obs["imu"][2], self.ep], np.float32), obs["imu"][2] + 0.5, nxt,
                            terminated and last, last)
            self.length[self.ep] += 1
            self.terminated[self.ep] = terminated and last
            obs = nxt
            if check is not None:
                check(self)
        self.uid += 1
        self.ep += 1


def check_windows(feeder: Feeder, batch_size: int = 4) -> None:
    buf = feeder.buffer
    b0, n = buf.burn_in, buf.train_len
    batch = buf.sample(batch_size)
    lo = buf.live[0]
    imu = batch.obs["imu"].numpy()
    code = np.rint(batch.obs["front_depth"].numpy()[:, :, 0] / DEPTH_STEP_M).astype(int)
    assert batch.obs["front_depth"].shape == (batch_size, b0 + n + 1, 1, SIZE, SIZE)
    reset, mask = batch.reset.numpy(), batch.mask.numpy()[..., 0]
    for b in range(batch_size):
        ep, t, uid = (imu[b, :, i].astype(int) for i in range(3))
        assert (code[b] == (uid[:, None, None] % 250 + 1)).all()  # frames and vectors of one row
        s = b0
        assert mask[b, 0] == 1 and t[s] < feeder.length[ep[s]]
        for k in range(n):  # the mask holds exactly the stored transitions of the start's episode
            assert mask[b, k] == (t[s] + k < feeder.length[ep[s]]), (k, t[s], feeder.length[ep[s]])
        counted = [s + k for k in range(n) if mask[b, k]]
        for k, j in enumerate(counted):
            assert (ep[j], t[j], uid[j]) == (ep[s], t[s] + k, uid[s] + k)
            assert (ep[j + 1], t[j + 1], uid[j + 1]) == (ep[j], t[j] + 1, uid[j] + 1)  # its next observation
            assert batch.rewards[b, k, 0] == uid[j] + 0.5 and batch.actions[b, k, 0] == uid[j]
            last = t[j] + 1 == feeder.length[ep[j]]
            assert batch.terminated[b, k, 0] == float(last and feeder.terminated[ep[j]])
        # the memory of the counted steps and their next rows: consecutive rows since the last reset
        r = max(j for j in range(s + 1) if reset[b, j])
        for j in range(r, counted[-1] + 2):
            assert uid[j] >= lo and uid[j] == uid[r] + j - r and ep[j] == ep[r], "a row from another time"
            assert reset[b, j] == (j == r), "a reset inside the history"
        # the memory starts at the latest of: the window's first row, the episode's start, the oldest row kept
        assert r == s - min(b0, t[s], uid[s] - lo), (r, s, t[s], uid[s], lo)


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(burn_in=st.integers(0, 4), train_len=st.integers(1, 5), extra=st.integers(0, 25),
       episodes=st.lists(st.tuples(st.integers(1, 12), st.booleans()), min_size=1, max_size=25))
def test_windows_are_true_history_across_wrap_arounds(burn_in, train_len, extra, episodes):
    buf = SequenceReplay(SPEC, 2, burn_in + train_len + 1 + extra, burn_in, train_len, seed=3)
    feeder = Feeder(buf)
    for steps, terminated in episodes:
        feeder.episode(steps, terminated, check_windows)


def test_many_wrap_arounds_short_and_long_episodes():
    buf = SequenceReplay(SPEC, 2, 23, burn_in=3, train_len=4, seed=0)
    feeder = Feeder(buf)
    rng = np.random.default_rng(0)
    for _ in range(60):  # ~ 20 wrap-arounds
        feeder.episode(int(rng.choice([1, 2, 5, 9, 30])), bool(rng.random() < 0.5))
        check_windows(feeder, 16)
    assert buf.live[1] > 20 * buf.capacity
    assert len(buf) == int(buf._valid.sum()) and len(buf) < buf.capacity


def test_an_observation_that_does_not_continue_starts_an_episode():
    buf = SequenceReplay(SPEC, 2, 20, burn_in=1, train_len=2)
    a = np.zeros(2, np.float32)
    buf.add(_obs(0, 0, 0), a, 0.0, _obs(1, 0, 1), False, False)
    buf.add(_obs(5, 1, 0), a, 0.0, _obs(6, 1, 1), False, False)  # not row 1: a new episode
    assert buf._start[:4].tolist() == [True, False, True, False]
    assert buf._valid[:4].tolist() == [True, False, True, False] and len(buf) == 2


def test_state_dict_round_trip_samples_the_same():
    buf = SequenceReplay(SPEC, 2, 40, burn_in=2, train_len=3, seed=7)
    feeder = Feeder(buf)
    for steps in (4, 7, 2):
        feeder.episode(steps, False)
    state = buf.state_dict()
    assert len(state["arrays"]["valid"]) == 16 and state["arrays"]["frames/front_depth"].dtype == torch.uint8
    other = SequenceReplay(SPEC, 2, 40, burn_in=2, train_len=3, seed=99)
    other.load_state_dict(state)
    x, y = buf.sample(5), other.sample(5)
    for name in ("reset", "actions", "rewards", "terminated", "mask"):
        assert torch.equal(getattr(x, name), getattr(y, name)), name
    assert all(torch.equal(x.obs[k], y.obs[k]) for k in x.obs)


def test_acting_sees_the_replay_inputs():
    """The actor's live input (newest frames, quantized) equals the sampled rows bit for bit."""
    buf = SequenceReplay(SPEC, 2, 10, burn_in=0, train_len=1)
    obs, nxt = _obs(0, 0, 0), _obs(1, 0, 1)
    obs["front_depth"][-1] = np.random.default_rng(1).uniform(0.5, 4.5, (SIZE, SIZE))  # not on the code grid
    buf.add(obs, np.zeros(2, np.float32), 0.0, nxt, True, True)
    batch = buf.sample(1)
    live = obs_to_tensors(step_spec(SPEC), newest_frames(SPEC, obs))
    for k, v in live.items():
        assert torch.equal(v[0], batch.obs[k][0, 0]), k
