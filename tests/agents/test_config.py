"""Config presets, validation and ``--set`` overrides."""

from __future__ import annotations

import json

import pytest

from flipper_rl.agents.config import PRESETS, AgentConfig, apply_sets, make_config


def test_presets():
    paper = make_config("paper")
    assert (paper.actor_lr, paper.critic_lr, paper.tau) == (1e-6, 1e-6, 1e-5)
    assert paper.buffer_size == 45000 and paper.noise == "ou" and paper.max_episode_steps == 150
    assert paper.reward == "paper"
    fast = make_config("fast")
    assert (fast.actor_lr, fast.critic_lr, fast.tau, fast.batch_size) == (1e-4, 1e-3, 5e-3, 64)
    assert set(PRESETS) == {"paper", "fast"}


def test_every_field_documented_and_settable():
    import inspect

    source = inspect.getsource(AgentConfig)
    cfg = AgentConfig()
    for name, value in cfg.to_json().items():
        assert f'    {name}:' in source
        after = source.split(f"    {name}:", 1)[1].split("\n", 2)[1]
        assert after.strip().startswith('"""'), f"field {name} lacks a docstring"
        if isinstance(value, tuple | list):
            text = ",".join(map(str, value))
        elif isinstance(value, dict):
            text = json.dumps(value)
        else:
            text = "none" if value is None else str(value)
        assert getattr(apply_sets(cfg, [f"{name}={text}"]), name) == value


def test_set_parses_types():
    cfg = make_config("fast", sets=["tau=0.02", "total_steps=2e4", "net=3d", "hidden=64,32",
                                    "random_warmup=false", "max_episode_steps=none",
                                    'env_kwargs={"proprioception": true}'])
    assert cfg.tau == 0.02 and cfg.total_steps == 20000 and cfg.net == "3d"
    assert cfg.hidden == (64, 32) and cfg.random_warmup is False
    assert cfg.max_episode_steps is None and cfg.env_kwargs == {"proprioception": True}


@pytest.mark.parametrize(("item", "names"), [
    ("taux=1", ["taux", "allowed"]),
    ("tau=fast", ["'tau'", "'fast'", "float"]),
    ("tau=0", ["'tau'", "(0, 1]"]),
    ("net=4d", ["'net'", "'2d'", "'3d'"]),
    ("batch_size=3.5", ["'batch_size'", "int"]),
    ("random_warmup=maybe", ["'random_warmup'", "bool"]),
    ("hidden=a,b", ["'hidden'", "integers"]),
    ("env_kwargs=[1]", ["'env_kwargs'", "JSON object"]),
    ("gamma=1.5", ["'gamma'", "[0, 1]"]),
    ("batch_size=100000", ["'batch_size'", "buffer_size"]),
    ("noise", ["field=value"]),
])
def test_bad_values_name_field_and_allowed(item, names):
    with pytest.raises(ValueError) as info:
        make_config("fast", sets=[item])
    for name in names:
        assert name in str(info.value)


def test_bad_preset_and_direct_values():
    with pytest.raises(ValueError, match="preset"):
        make_config("slow")
    with pytest.raises(ValueError, match="'actor_lr'"):
        AgentConfig(actor_lr=-1.0)
    with pytest.raises(ValueError, match="'seed'"):
        AgentConfig(seed="0")


def test_json_round_trip():
    cfg = make_config("paper", sets=["hidden=8,8", "net=3d"])
    back = AgentConfig.from_json(json.loads(json.dumps(cfg.to_json())))
    assert back == cfg
    with pytest.raises(ValueError, match="unknown"):
        AgentConfig.from_json({**cfg.to_json(), "bogus": 1})
