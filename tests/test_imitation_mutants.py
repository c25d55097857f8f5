"""The demonstration dataset and the behaviour-cloning epoch, slot by slot (pinned by mutation testing:
``scripts/mutation.py imitation``). A synthetic observation layout keeps every test far under a second."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from gymnasium import spaces
from torch import nn

from flipper_rl.agents.imitation import DemoDataset, bc_epoch
from flipper_rl.agents.obs import ObsSpec
from flipper_rl.depth_codec import decode_depth, encode_depth

SPACE = spaces.Dict({"depth": spaces.Box(0.0, 4.5, (2, 3, 4), np.float32),
                     "imu": spaces.Box(-50.0, 50.0, (3,), np.float32)})
SPEC = ObsSpec.from_space(SPACE)


def _obs(i: int) -> dict[str, np.ndarray]:
    """Observation number ``i``: depth off the codec's grid (so it is really quantized), a distinct IMU."""
    rng = np.random.default_rng(i)
    depth = rng.uniform(0.5, 4.4, (2, 3, 4)).astype(np.float32)
    depth[0, 0, 0] = 0.0  # "no reading"
    return {"depth": depth, "imu": np.array([i, -i, 0.5 * i], np.float32)}


def _action(i: int) -> np.ndarray:
    return np.array([i / 10, -i / 20], np.float32)


def test_capacity_must_be_at_least_one():
    with pytest.raises(ValueError, match=r"capacity=0 must be >= 1"):
        DemoDataset(SPEC, 2, capacity=0)
    one = DemoDataset(SPEC, 2, capacity=1)
    one.add(_obs(0), _action(0))
    one.add(_obs(1), _action(1))
    assert one.size == 1 and one.cursor == 0
    np.testing.assert_array_equal(one.actions[0], _action(1))


def test_storage_layout_is_uint8_codes_and_float32_vectors():
    data = DemoDataset(SPEC, 2, capacity=5)
    assert data.size == 0 and data.cursor == 0 and data.capacity == 5
    assert data.data["depth"].dtype == np.uint8 and data.data["depth"].shape == (5, 2, 3, 4)
    assert data.data["imu"].dtype == np.float32 and data.data["imu"].shape == (5, 3)
    assert data.actions.dtype == np.float32 and data.actions.shape == (5, 2)
    assert not data.data["depth"].any() and not data.data["imu"].any() and not data.actions.any()


def test_ring_buffer_keeps_the_newest_samples_in_their_slots():
    data = DemoDataset(SPEC, 2, capacity=3)
    sizes, cursors = [], []
    for i in range(5):
        data.add(_obs(i), _action(i))
        sizes.append(data.size)
        cursors.append(data.cursor)
    assert sizes == [1, 2, 3, 3, 3]
    assert cursors == [1, 2, 0, 1, 2]
    for slot, sample in enumerate((3, 4, 2)):  # samples 3 and 4 overwrote 0 and 1
        np.testing.assert_array_equal(data.data["depth"][slot], encode_depth(_obs(sample)["depth"]))
        np.testing.assert_array_equal(data.data["imu"][slot], _obs(sample)["imu"])
        np.testing.assert_array_equal(data.actions[slot], _action(sample))


def test_batch_returns_decoded_depth_vectors_and_expert_actions():
    data = DemoDataset(SPEC, 2, capacity=4)
    for i in range(4):
        data.add(_obs(i), _action(i))
    obs, actions = data.batch(np.array([2, 0, 2]))
    assert set(obs) == {"depth", "imu"}
    assert obs["depth"].dtype == torch.float32 and obs["depth"].shape == (3, 2, 3, 4)
    for row, i in enumerate((2, 0, 2)):
        np.testing.assert_array_equal(obs["depth"][row].numpy(), decode_depth(encode_depth(_obs(i)["depth"])))
        np.testing.assert_array_equal(obs["imu"][row].numpy(), _obs(i)["imu"])
        np.testing.assert_array_equal(actions[row].numpy(), _action(i))
    assert obs["depth"][0, 0, 0, 0].item() == 0.0  # the "no reading" code decodes to exactly 0 m


def test_state_dict_holds_the_filled_part_and_restores_the_ring():
    data = DemoDataset(SPEC, 2, capacity=4)
    for i in range(3):
        data.add(_obs(i), _action(i))
    state = data.state_dict()
    assert state["size"] == 3 and state["cursor"] == 3
    assert set(state["data"]) == {"depth", "imu"}
    assert all(isinstance(v, torch.Tensor) for v in (*state["data"].values(), state["actions"]))
    assert state["data"]["depth"].shape == (3, 2, 3, 4) and state["actions"].shape == (3, 2)
    np.testing.assert_array_equal(state["actions"].numpy(), data.actions[:3])
    np.testing.assert_array_equal(state["data"]["depth"].numpy(), data.data["depth"][:3])
    data.add(_obs(9), _action(9))  # the saved state is a copy, not a view of the live arrays
    np.testing.assert_array_equal(state["actions"].numpy(), [_action(i) for i in range(3)])

    restored = DemoDataset(SPEC, 2, capacity=4)
    restored.load_state_dict(state)
    assert restored.size == 3 and restored.cursor == 3
    for k in ("depth", "imu"):
        np.testing.assert_array_equal(restored.data[k][:3], state["data"][k].numpy())
    np.testing.assert_array_equal(restored.actions[:3], [_action(i) for i in range(3)])
    restored.add(_obs(7), _action(7))  # continues where the saved ring stood
    np.testing.assert_array_equal(restored.actions[3], _action(7))
    assert restored.size == 4 and restored.cursor == 0


def test_load_refuses_more_samples_than_capacity_but_takes_exactly_capacity():
    full = DemoDataset(SPEC, 2, capacity=3)
    for i in range(3):
        full.add(_obs(i), _action(i))
    same = DemoDataset(SPEC, 2, capacity=3)
    same.load_state_dict(full.state_dict())
    assert same.size == 3 and same.cursor == 0
    with pytest.raises(ValueError, match="checkpoint holds 3 samples, more than capacity 2"):
        DemoDataset(SPEC, 2, capacity=2).load_state_dict(full.state_dict())


class _ImuActor(nn.Module):
    """A linear map of the IMU vector: enough to see what ``bc_epoch`` feeds and fits."""

    def __init__(self) -> None:
        super().__init__()
        self.lin = nn.Linear(3, 2)

    def forward(self, obs):
        return self.lin(obs["imu"])


def _filled(n: int) -> DemoDataset:
    data = DemoDataset(SPEC, 2, capacity=16)
    for i in range(n):
        data.add(_obs(i), _action(i))
    return data


def test_bc_epoch_visits_every_sample_once_in_rng_order_and_returns_the_mean_batch_loss():
    torch.manual_seed(0)
    data, actor = _filled(10), _ImuActor()
    optimizer = torch.optim.SGD(actor.parameters(), lr=0.0)  # no learning: the losses are computable
    seen, batch = [], data.batch

    def spy(idx):
        seen.append(np.array(idx))
        return batch(idx)

    data.batch = spy
    loss = bc_epoch(actor, optimizer, data, 4, np.random.default_rng(5))
    order = np.random.default_rng(5).permutation(10)
    assert [len(s) for s in seen] == [4, 4, 2]
    np.testing.assert_array_equal(np.concatenate(seen), order)
    with torch.no_grad():
        want = [nn.functional.mse_loss(actor(obs), target).item()
                for obs, target in (batch(order[i:i + 4]) for i in (0, 4, 8))]
    assert loss == pytest.approx(np.mean(want), rel=1e-6)
    assert not actor.training, "the actor is left in eval mode"


def test_bc_epoch_trains_in_train_mode_and_moves_toward_the_expert():
    torch.manual_seed(0)
    data, actor = _filled(8), _ImuActor()
    modes = []
    actor.register_forward_pre_hook(lambda module, args: modes.append(module.training))
    optimizer = torch.optim.SGD(actor.parameters(), lr=1e-3)
    steps = []
    optimizer.register_step_post_hook(lambda opt, args, kwargs: steps.append(1))
    obs, target = data.batch(np.arange(8))
    with torch.no_grad():
        before = nn.functional.mse_loss(actor(obs), target).item()
    modes.clear()
    bc_epoch(actor, optimizer, data, 3, np.random.default_rng(0))
    assert modes == [True, True, True] and len(steps) == 3  # ceil(8 / 3) minibatches, one step each
    with torch.no_grad():
        after = nn.functional.mse_loss(actor(obs), target).item()
    assert after < before


def test_bc_epoch_on_an_empty_dataset_is_nan_without_a_step():
    actor = _ImuActor()
    params = [p.detach().clone() for p in actor.parameters()]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # NaN said plainly, not numpy's "mean of empty slice" warning
        loss = bc_epoch(actor, torch.optim.SGD(actor.parameters(), lr=1.0), _filled(0), 4, np.random.default_rng(0))
    assert np.isnan(loss)
    assert all(torch.equal(a, b) for a, b in zip(params, actor.parameters(), strict=True))
