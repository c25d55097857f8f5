"""Run configs: presets, validation of every field, ``--set`` overrides, JSON round trip."""

from __future__ import annotations

import dataclasses
import inspect
import json

import pytest

from flipper_rl.agents.registry import ALGORITHMS, algorithm
from flipper_rl.training.config import RunConfig, make_config
from flipper_rl.training.overrides import apply_sets
from flipper_rl.training.presets import PRESETS


def test_presets():
    paper = make_config("paper")
    assert paper.algo == "ddpg" and paper.preset == "paper"
    assert (paper.agent.actor_lr, paper.agent.critic_lr, paper.agent.tau) == (1e-6, 1e-6, 1e-5)
    assert paper.agent.buffer_size == 45000 and paper.agent.noise == "ou" and paper.env.max_episode_steps == 150
    assert paper.env.reward == "paper"
    fast = make_config("fast")
    assert (fast.agent.actor_lr, fast.agent.critic_lr, fast.agent.tau, fast.agent.batch_size) == (1e-4, 1e-3, 5e-3, 64)
    climb = make_config("climb")
    assert climb.algo == "dagger" and climb.loop.total_steps is None
    assert climb.env.env_kwargs == {"terrain": "train", "proprioception": True}
    assert climb.env.eval_env_kwargs == {"terrain": "standard"}
    scratch = make_config("scratch")
    assert scratch.algo == "sac" and scratch.agent.asymmetric_critic and not scratch.agent.network.critic_depth
    assert scratch.env.reward == "shaped" and scratch.env.env_kwargs["privileged"] is True
    multi = make_config("climb-multi")
    assert multi.algo == "dagger" and multi.env.env_id == "flipper_rl/FlipperTerrain-v0"
    assert multi.env.env_kwargs["terrain"] == "multi-train" and multi.env.eval_env_kwargs == {"terrain": "mixed"}
    finetune = make_config("finetune")
    assert finetune.algo == "td3" and finetune.agent.init_policy == "pretrained-dagger" and finetune.agent.bc_alpha > 0
    assert finetune.env.reward == "paper" and finetune.agent.asymmetric_critic
    qf = make_config("finetune-qf")
    assert qf.agent.bc_q_filter and not finetune.agent.bc_q_filter and qf.env.eval_env_kwargs == {"terrain": "train"}
    assert qf.agent.init_policy == finetune.agent.init_policy and qf.env.env_kwargs == finetune.env.env_kwargs
    recurrent = make_config("recurrent")
    assert recurrent.algo == "rsac" and recurrent.loop.num_envs == 1 and not recurrent.agent.network.critic_depth
    assert recurrent.env.env_kwargs == scratch.env.env_kwargs and recurrent.agent.network == scratch.agent.network
    quick = make_config("scratch-fast")
    assert (quick.agent.n_step, quick.loop.num_envs, quick.loop.total_steps) == (3, 1, 20_000)
    # the recipe of the runs it reports (benchmarks/scratch_nstep.toml: `scratch` and these three)
    swept = make_config("scratch", overrides={"n_step": 3, "num_envs": 1, "total_steps": 20_000})
    assert quick.to_json() | {"preset": None} == swept.to_json() | {"preset": None}
    passenger = make_config("climb-passenger")
    assert passenger.env.env_kwargs == {"terrain": "multi-train", "proprioception": True, "robot": "tracked-chair",
                                        "randomization": "full:train"}
    assert passenger.env.eval_env_kwargs == {"terrain": "mixed"} and "robot" not in passenger.env.eval_env_kwargs
    comfort = make_config("finetune-comfort")
    assert comfort.agent.init_policy == "pretrained-passenger" and comfort.env.reward == "comfort"
    assert comfort.env.env_kwargs["robot"] == comfort.env.eval_env_kwargs["robot"] == "tracked-chair-cushion"
    assert comfort.env.env_kwargs["physics_dt_s"] == comfort.env.eval_env_kwargs["physics_dt_s"] == 0.00125
    ride = make_config("climb-comfort")
    assert ride.env.env_kwargs["terrain"] == "flights-train" and ride.env.env_kwargs["actions"] == ["flippers", "speed"]
    assert ride.env.eval_env_kwargs["randomization"] is None  # the 80 kg check is not redrawn
    speed = make_config("finetune-comfort-speed")
    assert speed.agent.init_policy == "docs/comfort/climb-comfort-run/student.pt" and speed.env.reward == "comfort"
    assert speed.env.env_kwargs["actions"] == ride.env.env_kwargs["actions"]  # the student's action space
    carry = make_config("carry-teacher")  # the constrained teacher: held-out terrain, the heaviest passenger
    assert carry.algo == "sac-lag" and carry.env.env_id == "flipper_rl/PassengerChair-v0"
    assert carry.env.env_kwargs["terrain"] == "carry-train" and carry.env.eval_env_kwargs["terrain"] == "carry-heldout"
    assert carry.env.eval_env_kwargs["passenger_kg"] == 120.0 and carry.agent.network.actor_privileged
    every_mass = make_config("carry-teacher-all")  # the same teacher on the whole 40-120 kg range
    assert every_mass.env.env_kwargs == {**carry.env.env_kwargs, "randomization": "passenger"}
    assert every_mass.to_json()["agent"] == carry.to_json()["agent"] and every_mass.loop.total_steps == 300_000
    student = make_config("carry-student")  # the camera student of the committed teacher, every lever
    assert student.algo == "dagger" and student.agent.expert == "docs/guard/carry-teacher-s0/best-500k.pt"
    assert student.env.env_kwargs["privileged"] and not student.agent.network.actor_privileged
    assert student.env.env_kwargs["randomization"] == "full:train" and student.agent.standard_fraction == 0.0
    assert make_config("climb").agent.expert == "scripted"
    flights = make_config("teacher-student-flights")  # checked on the held-out flights it is scored on, both ways
    assert flights.env.env_id == "flipper_rl/FlipperTerrain-v0" and flights.env.env_kwargs["terrain"] == "flights-train"
    assert flights.agent.switch_eval_terrains == ("heldout", "stairs-down-heldout")
    scored = (flights.env.eval_env_kwargs["terrain"], *flights.env.eval_also_terrains)
    assert scored == ("stairs-down-heldout", "heldout")
    noparams = make_config("teacher-student-noparams")
    assert flights.agent.teacher.network.actor_privileged_drop == noparams.agent.teacher.network.actor_privileged_drop
    assert set(PRESETS) == {"paper", "fast", "climb", "scratch", "scratch-fast", "climb-multi", "climb-passenger",
                            "climb-comfort", "finetune", "finetune-qf", "finetune-comfort", "finetune-comfort-speed",
                            "recurrent", "teacher-student", "teacher-student-noparams", "teacher-student-flights",
                            "teacher-student-multi", "teacher-student-multi-kinds", "teacher-student-multi-checked",
                            "carry-teacher", "carry-teacher-all", "carry-student", "carry-student-recurrent",
                            "carry-finetune"}
    assert make_config() == fast  # no preset and no algo: fast
    assert make_config(algo="ddpg").agent.actor_lr == 1e-4


def _text(value) -> str:
    if isinstance(value, tuple | list):
        return ",".join(map(str, value))
    if isinstance(value, dict):
        return json.dumps(value)
    return "none" if value is None else str(value)


@pytest.mark.parametrize("algo", list(ALGORITHMS))
def test_every_field_documented_and_settable_by_path_and_by_name(algo):
    cfg = make_config(algo=algo)
    for path, (owner, f) in cfg.leaves().items():
        # the class that declares the field: a shared base (e.g. the off-policy config) or the config itself
        declaring = next(c for c in type(owner).__mro__ if f.name in vars(c).get("__annotations__", {}))
        source = inspect.getsource(declaring)
        after = source.split(f"    {f.name}:", 1)[1].split("\n", 2)[1]
        assert after.strip().startswith('"""'), f"field {path} lacks a docstring"
        value = getattr(owner, f.name)
        assert _leaf(apply_sets(cfg, [f"{path}={_text(value)}"]), path) == value
    assert _leaf(apply_sets(cfg, ["seed=7"]), "loop.seed") == 7


def _leaf(cfg: RunConfig, path: str):
    owner, f = cfg.leaves()[path]
    return getattr(owner, f.name)


def test_set_parses_types():
    cfg = make_config("fast", sets=["tau=0.02", "total_steps=2e4", "net=3d", "hidden=64,32",
                                    "random_warmup=false", "max_episode_steps=none",
                                    'env_kwargs={"proprioception": true}', "checkpoint_every_s=30"])
    assert cfg.agent.tau == 0.02 and cfg.loop.total_steps == 20000 and cfg.agent.network.net == "3d"
    assert cfg.agent.network.hidden == (64, 32) and cfg.agent.random_warmup is False
    assert cfg.env.max_episode_steps is None and cfg.env.env_kwargs == {"proprioception": True}
    assert cfg.loop.checkpoint_every_s == 30.0


def test_set_takes_a_tuple_as_commas_or_a_json_list_with_spaces_stripped():
    for text in ("heldout, stairs-down-heldout", '["heldout", "stairs-down-heldout"]'):
        cfg = make_config("teacher-student", sets=[f"agent.switch_eval_terrains={text}",
                                                      "agent.teacher.network.hidden=[64, 32]"])
        assert cfg.agent.switch_eval_terrains == ("heldout", "stairs-down-heldout")
        assert cfg.agent.teacher.network.hidden == (64, 32)


@pytest.mark.parametrize(("item", "names"), [
    ("taux=1", ["taux", "allowed"]),
    ("tau=fast", ["tau", "'fast'", "number"]),
    ("tau=0", ["tau", "> 0"]),
    ("net=4d", ["net", "'2d'", "'3d'"]),
    ("batch_size=3.5", ["batch_size", "whole number"]),
    ("random_warmup=maybe", ["random_warmup", "true or false"]),
    ("hidden=a,b", ["hidden", "integers"]),
    ("hidden=[64, [32]]", ["hidden", "integers"]),
    ("hidden=[64, 32", ["hidden", "integers"]),
    ("hidden=[64.5, 32]", ["hidden", "integers"]),
    ("hidden=[null]", ["hidden", "integers"]),
    ("env_kwargs=[1]", ["env_kwargs", "JSON object"]),
    ("gamma=1.5", ["gamma", "<= 1"]),
    ("batch_size=50000", ["batch_size", "buffer_size"]),
    ("noise", ["name=value"]),
    # the reproductions: accepted before, then hung or died far from the cause
    ("updates_per_step=inf", ["updates_per_step", "finite"]),
    ("updates_per_step=1e9", ["updates_per_step", "<= 64"]),
    ("actor_lr=inf", ["actor_lr", "finite"]),
    ("critic_lr=inf", ["critic_lr", "finite"]),
    ("noise_sigma=inf", ["noise_sigma", "finite"]),
    ("noise_sigma=nan", ["noise_sigma", "finite"]),
    ("seed=-1", ["seed", ">= 0"]),
    ("device=tpu", ["device", "'cpu'"]),
    ("checkpoint_every_s=0", ["checkpoint_every_s", "> 0"]),
    ("noise_theta=2", ["noise_theta", "noise_dt"]),
])
def test_bad_values_name_field_and_allowed(item, names):
    with pytest.raises(ValueError) as info:
        make_config("fast", sets=[item])
    for name in names:
        assert name in str(info.value)


def test_bad_preset_algo_and_direct_values():
    with pytest.raises(ValueError, match="preset"):
        make_config("slow")
    with pytest.raises(ValueError, match="algo"):
        make_config(algo="ppo9")
    with pytest.raises(ValueError, match="climb.*dagger"):
        make_config("climb", algo="ddpg")
    config_cls, _ = algorithm("ddpg")
    with pytest.raises(ValueError, match="actor_lr"):
        config_cls(actor_lr=-1.0)
    with pytest.raises(ValueError, match="seed"):
        make_config("fast", overrides={"seed": "0"})
    with pytest.raises(ValueError, match="iterations"):  # a dagger field is not a ddpg field
        make_config("fast", sets=["iterations=3"])


@pytest.mark.parametrize("preset", list(PRESETS))
def test_json_round_trip(preset):
    # every network's hidden layers and conv variant, by path (teacher-student has two networks)
    paths = [p for p in make_config(preset).leaves() if p.endswith((".network.hidden", ".network.net"))]
    cfg = make_config(preset, sets=[f"{p}={'8,8' if p.endswith('hidden') else '3d'}" for p in paths])
    back = RunConfig.from_json(json.loads(json.dumps(cfg.to_json())))
    assert back == cfg
    with pytest.raises(ValueError, match="bogus"):
        RunConfig.from_json({**cfg.to_json(), "agent": {**cfg.to_json()["agent"], "bogus": 1}})
    with pytest.raises(ValueError, match="older"):
        RunConfig.from_json({"actor_lr": 1e-4})  # a pre-seam flat config


def test_configs_are_plain_dataclasses_per_part():
    cfg = make_config("fast")
    assert [f.name for f in dataclasses.fields(cfg)] == ["algo", "env", "loop", "agent", "preset"]
    assert not set(cfg.to_json()["loop"]) & set(cfg.to_json()["agent"])  # names unique across parts


def test_a_config_does_not_alias_the_preset_table():
    first = make_config("carry-student")
    first.env.env_kwargs["terrain"] = "changed"
    first.env.eval_env_kwargs["passenger_kg"] = 1.0
    for preset in ("carry-student", "carry-finetune", "carry-teacher"):
        again = make_config(preset)
        assert again.env.env_kwargs["terrain"] == "carry-train"
        assert again.env.eval_env_kwargs["passenger_kg"] == 120.0
