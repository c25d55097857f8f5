"""Teacher-student (``distil``): the teacher reads the privileged state, hands over to a camera student
(DAgger with the teacher as expert), and a run resumes bit for bit in either phase."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from flipper_rl.agents.algorithms.distil import Distil, DistilConfig, TeacherExpert
from flipper_rl.agents.algorithms.sac import SACConfig
from flipper_rl.agents.net_config import NetConfig
from flipper_rl.agents.networks import actor_view, build_actor
from flipper_rl.agents.obs import PRIVILEGED_KEY, ObsSpec
from flipper_rl.agents.policies.actor import Policy
from flipper_rl.agents.protocol import Transition
from flipper_rl.storage import load_checkpoint
from flipper_rl.training.config import make_config
from flipper_rl.training.logger import read_metrics
from flipper_rl.training.run import train

SYNTH_ID = "FlipperSynthetic-v0"  # registered by tests/agents/conftest.py
TINY = NetConfig(hidden=(8,), conv_filters=(2,), vector_dim=4)


def _config(**changes) -> DistilConfig:
    teacher = SACConfig(network=NetConfig(actor_privileged=True, critic_depth=False, hidden=(16,), vector_dim=8),
                        asymmetric_critic=True, batch_size=8, buffer_size=256, learning_starts=10)
    from flipper_rl.agents.algorithms.dagger import DAggerConfig

    student = DAggerConfig(network=TINY, iterations=2, episodes_per_iteration=1, epochs_per_iteration=1, batch_size=8)
    return DistilConfig(**{"teacher": teacher, "student": student, "teacher_steps": 30, **changes})


def _env(episode_len: int = 10):
    return gym.make(SYNTH_ID, episode_len=episode_len, privileged=True)


def _agent(env, cfg: DistilConfig | None = None, seed: int = 0) -> Distil:
    torch.manual_seed(seed)
    return Distil(cfg or _config(), ObsSpec.from_space(env.observation_space), env.action_space,
                  np.random.SeedSequence(seed), SYNTH_ID)


def _drive(agent: Distil, env, steps: int, seed: int, success: bool = False, episode_info=None) -> list[str]:
    """The skeleton's calls for ``steps`` env steps (episodes restarted); the phase at each step.
    ``episode_info(episode index)``: extra step info of that episode (its terrain kind, its success)."""
    phases, episode = [], 0
    options = agent.begin_episode()
    obs, _ = env.reset(seed=seed, options=options)
    for i in range(steps):
        action = agent.act(obs, env.unwrapped)
        nxt, reward, terminated, truncated, info = env.step(action)
        if success:
            info = {**info, "success": True}
        if episode_info is not None:
            info = {**info, **episode_info(episode)}
        episode += terminated or truncated
        agent.observe(Transition(obs, action, reward, nxt, terminated, truncated, info))
        agent.update()
        phases.append(agent.phase)
        obs = nxt
        if terminated or truncated:
            agent.milestone = False
            agent.begin_episode()
            obs, _ = env.reset(seed=seed + i + 1)
    return phases


def test_the_teacher_reads_the_privileged_state_and_no_depth_the_student_the_reverse():
    env = _env()
    agent = _agent(env)
    teacher_keys = {k.name for k in agent.teacher.policy().spec.keys}
    student_keys = {k.name for k in agent.policy().spec.keys}
    assert PRIVILEGED_KEY in teacher_keys and not teacher_keys & {"front_depth", "back_depth"}
    assert PRIVILEGED_KEY not in student_keys and {"front_depth", "back_depth"} <= student_keys
    assert not agent.teacher.buffer.T  # no depth frames in the teacher's replay
    assert agent.policy().algo == "distil" and agent.teacher_policy().algo == "distil-teacher"


def test_the_hand_over_comes_at_the_step_budget_between_two_episodes():
    env = _env(episode_len=10)
    agent = _agent(env)
    phases = _drive(agent, env, 60, seed=0)
    # the budget (30 steps) is spent at the end of the third episode; the fourth is the student's
    assert phases[:30] == ["teacher"] * 30 and set(phases[30:]) == {"student"}
    assert agent.teacher.buffer is None and agent.student.dataset.size == 30


def test_the_hand_over_comes_early_once_the_teacher_succeeds_often_enough():
    env = _env(episode_len=5)
    agent = _agent(env, _config(teacher_steps=10_000, switch_window=3, switch_success=1.0))
    phases = _drive(agent, env, 20, seed=0, success=True)
    assert phases[:15] == ["teacher"] * 15 and set(phases[15:]) == {"student"}


@pytest.mark.parametrize("per_kind", [False, True])
def test_per_kind_the_hand_over_waits_for_the_kind_the_teacher_fails(per_kind):
    # kinds alternate; the teacher always succeeds on "ramp" and never on "mixed": 0.5 over both
    env = _env(episode_len=5)
    agent = _agent(env, _config(teacher_steps=10_000, switch_window=2, switch_success=0.5, switch_per_kind=per_kind))

    def info(episode: int) -> dict:
        kind = ("ramp", "mixed")[episode % 2]
        return {"terrain_kind": kind, "success": kind == "ramp"}
    phases = _drive(agent, env, 40, seed=0, episode_info=info)
    if per_kind:
        assert set(phases) == {"teacher"} and agent.teacher_success == 0.0
        assert {k: list(d) for k, d in agent.recent.items()} == {"ramp": [True, True], "mixed": [False, False]}
    else:  # the easy kind carries the rate: hand-over after the second episode
        assert phases[:10] == ["teacher"] * 10 and set(phases[10:]) == {"student"}


def test_a_teacher_that_never_reaches_the_goal_does_not_hand_over_early():
    env = _env(episode_len=5)
    agent = _agent(env, _config(teacher_steps=10_000, switch_window=2, switch_success=0.5))
    _drive(agent, env, 20, seed=0)  # the synthetic env reports no success
    assert agent.phase == "teacher"


def test_the_students_labels_are_the_teachers_deterministic_actions():
    env = _env()
    agent = _agent(env)
    _drive(agent, env, 45, seed=0)
    expert = TeacherExpert(agent.teacher)
    obs, _ = env.reset(seed=99)
    label = expert.act(obs)
    # the mean action, not a sample (the policy rescales to the env's bounds: a rounding apart)
    np.testing.assert_allclose(label, agent.teacher_policy()(obs), rtol=0, atol=1e-6)
    assert not np.array_equal(label, TeacherExpert(_agent(_env(), seed=5).teacher).act(obs))
    assert np.all(np.abs(label) <= 1.0)


@pytest.mark.parametrize("split_at", [17, 45])  # in the teacher's phase, in the student's
def test_an_agent_restored_mid_run_continues_bit_for_bit(split_at):
    straight_env, split_env = _env(), _env()
    straight = _agent(straight_env)
    _drive(straight, straight_env, split_at, seed=0)
    state = straight.state_dict()
    restored = _agent(split_env, seed=123)  # other initial weights: the state must overwrite them all
    restored.load_state_dict(state)
    assert restored.phase == straight.phase and restored.teacher.steps == straight.teacher.steps
    for agent in (straight, restored):
        _drive(agent, _env(), 30, seed=500)
    for a, b in ((straight.student.actor, restored.student.actor), (straight.teacher.actor, restored.teacher.actor)):
        for (name, x), y in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
            assert torch.equal(x, y), name


def test_a_run_trains_both_phases_logs_them_and_resumes_more_student_rounds(tmp_path):
    overrides = {"env.env_id": SYNTH_ID, "env.env_kwargs": {"episode_len": 10, "privileged": True},
                 "env.eval_env_kwargs": {}, "loop.eval_episodes": 1, "loop.log_every": 5,
                 "agent.teacher.network.hidden": (16,), "agent.teacher.network.vector_dim": 8,
                 "agent.teacher.batch_size": 8, "agent.teacher.buffer_size": 256, "agent.teacher.learning_starts": 10,
                 "agent.student.network.hidden": (8,), "agent.student.network.conv_filters": (2,),
                 "agent.student.network.vector_dim": 4,
                 "agent.student.episodes_per_iteration": 1, "agent.student.epochs_per_iteration": 1,
                 "agent.student.batch_size": 8, "agent.teacher_steps": 30}
    first = train(make_config("teacher-student", overrides={**overrides, "agent.student.iterations": 1}),
                  tmp_path / "run", progress=False)
    assert first["episodes"] == 4 and first["steps"] == 40  # 3 teacher episodes, 1 student round
    steps, phases = read_metrics(tmp_path / "run")["train/phase"]
    assert phases[0] == 0.0 and phases[-1] == 1.0 and steps[-1] == 40
    best = load_checkpoint(tmp_path / "run" / "best.pt", require=("policy",))
    student = Policy.from_payload(best)
    assert student.algo == "distil" and PRIVILEGED_KEY not in {k.name for k in student.spec.keys}
    straight = train(make_config("teacher-student", overrides={**overrides, "agent.student.iterations": 2}),
                     tmp_path / "straight", progress=False)
    resumed = train(make_config("teacher-student", overrides={**overrides, "agent.student.iterations": 2}),
                    tmp_path / "run", resume=True, progress=False)
    assert resumed["steps"] == straight["steps"] == 50
    a = load_checkpoint(tmp_path / "run" / "last.pt", require=("agent",))["agent"]["student"]["actor"]
    b = load_checkpoint(tmp_path / "straight" / "last.pt", require=("agent",))["agent"]["student"]["actor"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_student_that_would_read_the_privileged_state_is_refused_by_name():
    from flipper_rl.agents.algorithms.dagger import DAggerConfig

    with pytest.raises(ValueError, match=r"student.network.actor_privileged=True.*allowed: False"):
        DistilConfig(student=DAggerConfig(network=NetConfig(actor_privileged=True)))


def test_a_privileged_actor_needs_the_privileged_observation():
    spec = ObsSpec.from_space(gym.make(SYNTH_ID).observation_space)
    with pytest.raises(ValueError, match="actor_privileged=True needs the 'privileged' observation"):
        build_actor(spec, 2, NetConfig(actor_privileged=True))
    full = ObsSpec.from_space(_env().observation_space)
    assert {k.name for k in actor_view(full, NetConfig(actor_privileged=True)).keys} == {"imu", PRIVILEGED_KEY}
    assert PRIVILEGED_KEY not in {k.name for k in actor_view(full, NetConfig()).keys}


def test_a_teacher_is_not_exported_for_a_robot():
    from flipper_rl.export.graph import graph_io

    agent = _agent(_env())
    with pytest.raises(ValueError, match="privileged state .* export the camera student"):
        graph_io(agent.teacher_policy())


def test_a_checkpoint_from_before_the_per_kind_windows_loads_as_one_window():
    env = _env(episode_len=5)
    agent = _agent(env, _config(teacher_steps=10_000, switch_window=3))
    _drive(agent, env, 10, seed=0)
    state = agent.state_dict()
    assert state["recent"] == {"all": [False, False]}
    again = _agent(env, _config(teacher_steps=10_000, switch_window=3))
    again.load_state_dict({**state, "recent": [False, True]})  # the older layout: one list
    assert {k: list(d) for k, d in again.recent.items()} == {"all": [False, True]} and again.teacher_success == 0.5


# --- the hand-over check: the teacher on evaluation episodes of named terrains (real physics) ---------
def _ramp_env():
    from flipper_rl import TERRAIN_ENV_ID

    return gym.make(TERRAIN_ENV_ID, terrain="ramp-up", proprioception=True, privileged=True, max_episode_steps=5)


def _reached(episode: int) -> dict:  # every training episode counts as a success: the window passes
    return {"goal_reached": True}


def _ramp_agent(env, **changes) -> Distil:
    from flipper_rl import TERRAIN_ENV_ID

    torch.manual_seed(0)
    cfg = _config(**{"teacher_steps": 10_000, "switch_window": 1, "switch_success": 0.9, **changes})
    return Distil(cfg, ObsSpec.from_space(env.observation_space), env.action_space, np.random.SeedSequence(0),
                  TERRAIN_ENV_ID)


def test_a_teacher_that_passes_its_check_hands_over_after_the_window():
    # an untrained teacher drives up the gentle ramp (measured: 2 of 2): the check passes at once
    env = _ramp_env()
    agent = _ramp_agent(env, switch_eval_terrains=("ramp-up",), switch_eval_episodes=2)
    phases = _drive(agent, env, 10, seed=0, episode_info=_reached)
    assert phases[:5] == ["teacher"] * 5 and set(phases[5:]) == {"student"}
    assert agent.checks == 1 and agent.last_check == {"ramp-up": 1.0}
    assert agent.update()["phase"] == 1.0


def test_a_teacher_that_fails_its_check_trains_on_and_is_checked_again_on_fresh_episodes(monkeypatch):
    import flipper_rl.agents.algorithms.distil as distil

    seeds, real = [], distil.evaluate_env
    monkeypatch.setattr(distil, "evaluate_env", lambda env, c, n, seed: seeds.append(seed) or real(env, c, n, seed))
    env = _ramp_env()
    # nothing climbs a flight too slippery to climb; the ramp after it is not run once the flight misses
    agent = _ramp_agent(env, switch_window=2, switch_eval_terrains=("beyond-slippery-heldout", "ramp-up"),
                        switch_eval_episodes=1, switch_eval_seed=7)
    phases = _drive(agent, env, 20, seed=0, episode_info=_reached)
    assert set(phases) == {"teacher"}
    assert seeds == [7, 8]  # one check each two episodes, each on the next seeds
    assert agent.checks == 2 and agent.last_check == {"beyond-slippery-heldout": 0.0}
    metrics = agent.update()
    assert metrics["teacher_check"] == 0.0 and metrics["teacher_check/beyond-slippery-heldout"] == 0.0
    assert "teacher_check/ramp-up" not in metrics
    state = agent.state_dict()
    again = _ramp_agent(env, switch_window=2, switch_eval_terrains=("beyond-slippery-heldout", "ramp-up"))
    again.load_state_dict(state)
    assert (again.checks, again.since_check, again.last_check) == (2, 0, {"beyond-slippery-heldout": 0.0})


def test_the_check_has_its_own_bar_where_one_is_given():
    # the window's bar stays switch_success (0.9, met by every training episode here); the check is judged
    # by switch_eval_success: at 0 a flight nothing climbs passes it, at None the window's 0.9 fails it
    env = _ramp_env()
    for bar, hands_over in ((0.0, True), (None, False)):
        agent = _ramp_agent(env, switch_eval_terrains=("beyond-slippery-heldout",), switch_eval_episodes=1,
                            switch_eval_success=bar)
        phases = _drive(agent, env, 8, seed=0, episode_info=_reached)
        assert agent.last_check == {"beyond-slippery-heldout": 0.0}
        assert ("student" in phases) is hands_over


def test_a_check_terrain_that_does_not_exist_is_refused_by_name():
    with pytest.raises(ValueError, match=r"\['stairs-sideways'\] are not terrains; allowed: .*'heldout'"):
        _config(switch_eval_terrains=("heldout", "stairs-sideways"))


def test_a_check_without_the_training_envs_arguments_says_so():
    env = _ramp_env()
    agent = _ramp_agent(env, switch_eval_terrains=("ramp-up",))
    obs, _ = env.reset(seed=0)
    action = agent.teacher.act(obs, None)  # the teacher's own act: the agent never saw the env
    nxt, reward, _, _, info = env.step(action)
    with pytest.raises(RuntimeError, match="act\\(\\) was never given an env"):
        agent.observe(Transition(obs, action, reward, nxt, False, True, {**info, "goal_reached": True}))
