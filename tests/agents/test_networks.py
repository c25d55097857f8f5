"""Paper networks: shapes, ranges, linear conv branches, Box observations."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from torch import nn

from flipper_rl.agents.encoder import ConvBranch, ObsEncoder
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import build_actor, build_critic
from flipper_rl.agents.obs import ObsSpec, obs_to_tensors


def _batch(space, n=5):
    samples = [space.sample() for _ in range(n)]
    return {k: torch.stack([torch.as_tensor(s[k]) for s in samples]) for k in space.spaces}


@pytest.mark.parametrize(("net", "per_camera"), [("2d", 32 * 7 * 7), ("3d", 32 * 4 * 7 * 7)])
@pytest.mark.parametrize("proprio", [False, True])
def test_shapes_and_ranges(stacking_env_cls, net, per_camera, proprio):
    space = stacking_env_cls(proprio=proprio).observation_space
    spec = ObsSpec.from_space(space)
    actor, critic = build_actor(spec, 2, NetConfig(net=net)), build_critic(spec, 2, NetConfig(net=net))
    n_vec = 2 if proprio else 1
    assert actor.encoder.features_dim == 2 * per_camera + 64 * n_vec
    obs = _batch(space)
    with torch.no_grad():
        actor.out.weight.mul_(1e4)  # saturate the tanh to check the range
        a = actor(obs)
        q = critic(obs, a)
    assert a.shape == (5, 2) and q.shape == (5, 1)
    assert torch.all(a.abs() <= 1.0) and a.abs().max() > 0.5
    assert torch.isfinite(q).all()


@pytest.mark.parametrize("net", ["2d", "3d"])
def test_conv_branch_is_linear_and_channels_last(net):
    torch.manual_seed(0)
    branch = ConvBranch((4, 34, 34), net)
    assert not any(isinstance(m, nn.LeakyReLU | nn.ReLU | nn.Tanh) for m in branch.modules())
    fmt = torch.channels_last if net == "2d" else torch.channels_last_3d
    assert branch.convs[0].weight.is_contiguous(memory_format=fmt)
    x, y = torch.rand(3, 4, 34, 34), torch.rand(3, 4, 34, 34)
    zero = branch(torch.zeros_like(x))
    with torch.no_grad():
        torch.testing.assert_close(branch(2 * x + y) - zero,
                                   2 * (branch(x) - zero) + (branch(y) - zero),
                                   rtol=1e-4, atol=1e-4)


def test_channels_last_matches_plain_layout():
    torch.manual_seed(0)
    fast = ConvBranch((4, 34, 34), "2d", channels_last=True)
    plain = ConvBranch((4, 34, 34), "2d", channels_last=False)
    plain.load_state_dict(fast.state_dict())
    x = torch.rand(2, 4, 34, 34)
    with torch.no_grad():  # same features, up to the order of flattening (HWC vs CHW)
        a = fast(x).view(2, 7, 7, 32).permute(0, 3, 1, 2).flatten(1)
        torch.testing.assert_close(a, plain(x), rtol=1e-5, atol=1e-5)


def test_box_observation_uses_mlp_encoder():
    env = gym.make("Pendulum-v1")
    spec = ObsSpec.from_space(env.observation_space)
    enc = ObsEncoder(spec)
    assert enc.features_dim == 64 and not spec.stack_keys
    actor, critic = build_actor(spec, 1, NetConfig()), build_critic(spec, 1, NetConfig())
    obs = obs_to_tensors(spec, env.reset(seed=0)[0])
    assert actor(obs).shape == (1, 1) and critic(obs, actor(obs)).shape == (1, 1)


def test_critic_passes_action_gradient():
    env = gym.make("Pendulum-v1")
    spec = ObsSpec.from_space(env.observation_space)
    torch.manual_seed(0)
    critic = build_critic(spec, 1, NetConfig())
    a = torch.zeros(4, 1, requires_grad=True)
    critic({"obs": torch.randn(4, 3)}, a).sum().backward()
    assert a.grad is not None and a.grad.abs().sum() > 0


def test_unsupported_spaces_raise():
    with pytest.raises(ValueError, match="Box"):
        ObsSpec.from_space(gym.spaces.Discrete(3))
    with pytest.raises(ValueError, match="float depth"):
        ObsSpec.from_space(gym.spaces.Dict(
            {"img": gym.spaces.Box(0, 255, (4, 8, 8), dtype="uint8")}))


def test_too_many_conv_layers_for_the_input_is_a_clear_error():
    spec = ObsSpec.from_space(gym.spaces.Dict({"front_depth": gym.spaces.Box(0, 4.5, (4, 34, 34))}))
    build_actor(spec, 2, NetConfig(conv_filters=(4, 4, 4, 4)))  # 34 -> 16 -> 7 -> 3 -> 1 fits
    small = ObsSpec.from_space(gym.spaces.Dict({"front_depth": gym.spaces.Box(0, 4.5, (4, 12, 12))}))
    with pytest.raises(ValueError, match="conv_filters"):
        build_actor(small, 2, NetConfig(conv_filters=(4, 4, 4)))


@pytest.mark.parametrize(("field", "value"), [("net", "4d"), ("conv_filters", ()), ("conv_filters", (0,)),
                                              ("hidden", (8, -1)), ("vector_dim", 0), ("leaky_slope", float("nan"))])
def test_the_architecture_is_validated_once_in_netconfig(field, value):
    with pytest.raises(ValueError, match=field):
        NetConfig(**{field: value})


def test_twin_critics_with_a_shared_encoder_encode_once_and_keep_sharing_through_copies():
    import copy

    from flipper_rl.agents.common import soft_update
    from flipper_rl.agents.heads import TwinCritic

    spec = ObsSpec.from_space(spaces.Dict({
        "front_depth": spaces.Box(0.0, 5.0, (4, 34, 34), np.float32),
        "imu": spaces.Box(-10.0, 10.0, (6,), np.float32)}))
    cfg = NetConfig(conv_filters=(8, 16), vector_dim=16, hidden=(32, 32))
    torch.manual_seed(0)
    separate = TwinCritic(spec, 2, cfg)
    shared = TwinCritic(spec, 2, dataclasses.replace(cfg, twin_shared_encoder=True))
    n_enc = sum(p.numel() for p in shared.q1.encoder.parameters())
    n_sep, n_shared = (sum(p.numel() for p in m.parameters()) for m in (separate, shared))
    assert n_shared == n_sep - n_enc and shared.q1.encoder is shared.q2.encoder
    calls = []
    shared.q1.encoder.register_forward_hook(lambda *a: calls.append(1))
    obs = {"front_depth": torch.rand(5, 4, 34, 34) * 5, "imu": torch.randn(5, 6)}
    q1, q2 = shared(obs, torch.zeros(5, 2))
    assert len(calls) == 1 and q1.shape == q2.shape == (5, 1) and not torch.equal(q1, q2)
    # a target copy and a reload keep one encoder, so soft updates and Adam see one parameter set
    target = copy.deepcopy(shared)
    assert target.q1.encoder is target.q2.encoder
    soft_update(target, shared, 0.5)
    fresh = TwinCritic(spec, 2, dataclasses.replace(cfg, twin_shared_encoder=True))
    fresh.load_state_dict(shared.state_dict())
    assert fresh.q1.encoder is fresh.q2.encoder
    assert all(torch.equal(a, b) for a, b in zip(fresh.parameters(), shared.parameters(), strict=True))


def _privileged_space(dim: int) -> spaces.Dict:
    return spaces.Dict({"imu": spaces.Box(-1, 1, (6,), np.float32),
                        "privileged": spaces.Box(-100, 100, (dim,), np.float32)})


@pytest.mark.parametrize(("dim", "topology"), [(23, "pairs"), (27, "four")])
def test_a_privileged_actor_does_not_read_the_fields_it_drops(dim, topology):
    from flipper_rl.sim.flipper_topology import TOPOLOGIES
    from flipper_rl.sim.privileged import OBSTACLE_FIELDS, privileged_fields

    names = privileged_fields(tuple(s.name for s in TOPOLOGIES[topology]))
    assert len(names) == dim
    space = _privileged_space(dim)
    cfg = NetConfig(actor_privileged=True, critic_depth=False, hidden=(16,), vector_dim=8,
                    actor_privileged_drop=OBSTACLE_FIELDS)
    torch.manual_seed(0)
    actor = build_actor(ObsSpec.from_space(space), 2, cfg)
    # no scaling of the output layer: a tanh pushed to +-1 in float32 hides a changed input (it flaked so)
    space.seed(0)
    obs = {k: torch.as_tensor(v)[None] for k, v in space.sample().items()}
    base = actor(obs)
    for i, name in enumerate(names):
        moved = {**obs, "privileged": obs["privileged"].clone()}
        moved["privileged"][0, i] += 5.0
        changed = not torch.equal(actor(moved), base)
        assert changed == (name not in OBSTACLE_FIELDS), name


def test_dropping_privileged_fields_is_refused_with_the_names_allowed():
    from flipper_rl.sim.privileged import privileged_keep

    with pytest.raises(ValueError, match="without actor_privileged"):
        NetConfig(actor_privileged_drop=("rise_m",))
    with pytest.raises(ValueError, match=r"privileged field\(s\) \['rise'\]; allowed: \['x_m'"):
        privileged_keep(("rise",), 23)
    with pytest.raises(ValueError, match="a privileged vector of 5 entries; allowed: \\[23, 27\\]"):
        privileged_keep(("rise_m",), 5)
    cfg = NetConfig(actor_privileged=True, critic_depth=False, actor_privileged_drop=("rise",))
    with pytest.raises(ValueError, match="'rise'"):
        build_actor(ObsSpec.from_space(_privileged_space(23)), 2, cfg)
