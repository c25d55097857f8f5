"""The named presets of ``flipper-rl train --preset NAME``: an algorithm and the fields it changes.

A preset is applied on the algorithm's defaults (:func:`~flipper_rl.training.config.make_config`).
docs/algorithms.md lists them with the runs each one was made for; the docs page named beside each
has its results. A preset whose runs are reported keeps its values: a variant is a new preset.
"""

from __future__ import annotations

from typing import Any

from flipper_rl.sim.privileged_fields import OBSTACLE_FIELDS

# TD3+BC fine-tuning from the shipped DAgger controller, asymmetric critic, gyro term weighted up:
# `pretrained-finetune` (docs/results.md). actor_lr is small on purpose: at 3e-4 ten actor steps
# took `standard` success from 1.00 to 0.00.
_FINETUNE: dict[str, Any] = dict(
    env_kwargs={"terrain": "train", "proprioception": True, "privileged": True, "gyro_weight": [20.0, 20.0, 20.0]},
    eval_env_kwargs={"terrain": "standard"}, reward="paper", init_policy="pretrained-dagger",
    bc_alpha=0.2, actor_lr=1e-5, actor_delay_updates=2000, asymmetric_critic=True, critic_depth=False,
    vector_dim=32, hidden=(256, 256), exploration_std=0.05, random_warmup=False,
    batch_size=64, buffer_size=100_000, learning_starts=1000, updates_per_step=0.5,
    total_steps=30_000, eval_every=5000, eval_episodes=10, checkpoint_every=None,
    checkpoint_every_s=600, log_every=500, num_envs=1, torch_threads=1)
"""The ``finetune`` preset's fields (``finetune-qf`` changes a few)."""

# SAC from scratch with a camera-free asymmetric critic and the shaped reward: `pretrained-rl`
# (docs/results.md).
_SCRATCH: dict[str, Any] = dict(
    env_kwargs={"terrain": "train", "proprioception": True, "privileged": True},
    eval_env_kwargs={"terrain": "standard"}, reward="shaped", asymmetric_critic=True,
    critic_depth=False, conv_filters=(8, 16), vector_dim=32, hidden=(128, 128),
    batch_size=64, buffer_size=100_000, learning_starts=2000, total_steps=400_000,
    eval_every=5000, eval_episodes=5, checkpoint_every=None, checkpoint_every_s=600,
    log_every=500, num_envs=2, torch_threads=1)
"""The ``scratch`` preset's fields (``scratch-fast`` changes three)."""

# Teacher-student on every terrain kind (`multi-train`, evaluated on `mixed`): `teacher-student-multi`
# (docs/results.md).
_TEACHER_STUDENT_MULTI: dict[str, Any] = dict(
    env_id="flipper_rl/FlipperTerrain-v0",
    env_kwargs={"terrain": "multi-train", "proprioception": True, "privileged": True},
    eval_env_kwargs={"terrain": "mixed"}, reward="shaped", total_steps=None, eval_every=None, checkpoint_every=None,
    checkpoint_every_s=300, eval_episodes=5, eval_seed=10_000_000, log_every=500, torch_threads=1,
    **{"agent.teacher_steps": 100_000, "agent.student.iterations": 6, "agent.student.episodes_per_iteration": 30,
       "agent.student.standard_fraction": 0.15, "agent.student.capacity": 400_000})
"""The ``teacher-student-multi`` preset's fields (``teacher-student-multi-kinds`` changes two)."""

# The passenger chair's teacher: SAC with a Lagrange multiplier on the safety cost (tip-over, a chassis
# past 45 deg, a seat past 15 deg from level) on the privileged state, every lever, the comfort reward, the
# passenger drawn per episode from the training half, flights up and down and mixed courses, at the 2.5 ms
# physics step (twice the env steps of the 1.25 ms one; evaluated at 1.25 ms, where the seat's figures
# converge). lambda at most 10 and slow: at 100 and 0.05 per unit of cost it saturated within 30 episodes
# and the chair learned to stand still (docs/guard.md).
_CARRY_TEACHER: dict[str, Any] = dict(
    env_id="flipper_rl/PassengerChair-v0",
    env_kwargs={"terrain": "carry-train", "randomization": "passenger:train", "privileged": True,
                "physics_dt_s": 0.0025},
    eval_env_kwargs={"terrain": "carry-heldout", "randomization": None, "passenger_kg": 120.0,
                     "passenger_com_above_seat_m": 0.36, "physics_dt_s": 0.00125},
    reward="comfort", actor_privileged=True, critic_depth=False, asymmetric_critic=True, vector_dim=32,
    hidden=(128, 128), batch_size=256, buffer_size=200_000, learning_starts=2000, n_step=3,
    updates_per_step=0.5, cost_limit=1.0, lambda_lr=0.01, lambda_max=10.0, total_steps=150_000,
    eval_every=25_000, eval_episodes=10, eval_seed=10_000_000, checkpoint_every=None, checkpoint_every_s=300,
    log_every=1000, num_envs=1, torch_threads=1)
"""The ``carry-teacher`` preset's fields (``carry-teacher-all`` changes two)."""

_CARRY_STUDENT_ENV: dict[str, Any] = {"terrain": "carry-train", "randomization": "full:train", "privileged": True,
                                      "physics_dt_s": 0.0025}
"""The camera students' training env (``carry-student``, ``carry-finetune``): the teacher's, under the training
half of the whole `full` randomisation, not only the passenger's."""

PRESETS: dict[str, tuple[str, dict[str, Any]]] = {
    # The paper's DDPG learning setup; what it leaves open uses the DDPG paper's values
    # (docs/paper-reproduction.md; `ddpg-paper` in docs/benchmark.md).
    "paper": ("ddpg", dict(actor_lr=1e-6, critic_lr=1e-6, tau=1e-5, buffer_size=45000, noise="ou",
                           noise_sigma=0.2, noise_theta=0.15, noise_dt=1.0, max_episode_steps=150,
                           reward="paper", batch_size=64, learning_starts=64, random_warmup=False)),
    # DDPG with usual learning rates, for CPU-time experiments (docs/benchmark.md, `ddpg-fast`).
    "fast": ("ddpg", dict(actor_lr=1e-4, critic_lr=1e-3, tau=5e-3, buffer_size=45000, noise="ou",
                          noise_sigma=0.2, noise_theta=0.15, noise_dt=1.0, reward="paper",
                          batch_size=64, learning_starts=1000, random_warmup=True)),
    # DAgger from the scripted expert on the stairs: `pretrained-dagger` (docs/results.md).
    "climb": ("dagger", dict(env_kwargs={"terrain": "train", "proprioception": True},
                             eval_env_kwargs={"terrain": "standard"}, total_steps=None, eval_every=None,
                             checkpoint_every=None, eval_episodes=10, eval_seed=10_000_000, torch_threads=1)),
    # DAgger on every terrain kind, evaluated on the mixed course: `pretrained-multi` (docs/terrains.md).
    "climb-multi": ("dagger", dict(env_id="flipper_rl/FlipperTerrain-v0",
                                   env_kwargs={"terrain": "multi-train", "proprioception": True},
                                   eval_env_kwargs={"terrain": "mixed"}, total_steps=None, eval_every=None,
                                   checkpoint_every=None, eval_episodes=5, eval_seed=10_000_000, torch_threads=1,
                                   iterations=16, episodes_per_iteration=30, standard_fraction=0.15,
                                   capacity=400_000)),
    # DAgger for real passengers: the tracked chair (pitching seat, levelled by the chair itself) on every
    # terrain kind, with every episode's passenger (40-120 kg), friction, servos, belt speed, action delay
    # and sensor noise drawn from the training half of the `full` randomisation (docs/robustness.md).
    "climb-passenger": ("dagger", dict(env_id="flipper_rl/FlipperTerrain-v0",
                                       env_kwargs={"terrain": "multi-train", "proprioception": True,
                                                   "robot": "tracked-chair", "randomization": "full:train"},
                                       eval_env_kwargs={"terrain": "mixed"}, total_steps=None, eval_every=None,
                                       checkpoint_every=None, eval_episodes=5, eval_seed=10_000_000,
                                       torch_threads=1, iterations=10, episodes_per_iteration=24,
                                       standard_fraction=0.15, capacity=400_000)),
    # DAgger for the passenger's ride: the scripted expert with the chair's levers as simple rules (the seat
    # levelled by the chair, the belts slowed past an edge), on flights up and down, tracked-chair-cushion,
    # each episode's passenger from the training half of 40-120 kg; the student acts on flippers and speed
    # (docs/comfort.md). Ten rounds: the ride is judged on the last, not on a 5-episode success check.
    "climb-comfort": ("dagger", dict(env_id="flipper_rl/FlipperTerrain-v0",
                                     env_kwargs={"terrain": "flights-train", "proprioception": True,
                                                 "robot": "tracked-chair-cushion", "randomization": "passenger:train",
                                                 "actions": ["flippers", "speed"]},
                                     eval_env_kwargs={"terrain": "standard", "passenger_kg": 80.0,
                                                      "randomization": None},
                                     total_steps=None, eval_every=None, checkpoint_every=None, eval_episodes=5,
                                     eval_seed=10_000_000, torch_threads=1, iterations=10,
                                     episodes_per_iteration=24, standard_fraction=0.0, capacity=400_000)),
    # Teacher-student from scratch: SAC on the privileged state, then DAgger into the camera actor with the
    # teacher as expert; no scripted controller (docs/results.md, "Wall-clock to a climbing camera policy").
    "teacher-student": ("distil", dict(env_kwargs={"terrain": "train", "proprioception": True, "privileged": True},
                                       eval_env_kwargs={"terrain": "standard"}, reward="shaped", total_steps=None,
                                       eval_every=None, checkpoint_every=None, checkpoint_every_s=300,
                                       eval_episodes=10, eval_seed=10_000_000, log_every=500, torch_threads=1,
                                       **{"agent.student.iterations": 5})),
    # `teacher-student` whose teacher does not read the obstacle's parameters (rise, tread, steps, friction:
    # rise, tread and friction are the axes of the held-out split; a teacher reading them fails the held-out
    # cells it never saw, 0.70 held out on seed 1) and whose runs keep the snapshot that is best on the worse
    # of `standard` and held-out flights, 30 episodes each (at 10, 10 of 10 held out picked a round at 0.84
    # on 100: docs/results.md, "Teacher-student on every seed"). Three student rounds: with five, on seeds
    # 0-4, no round after the second was ever the best and held-out success fell in the later rounds
    # (0.73-0.93 at round 5), while the run took 323-432 s.
    "teacher-student-noparams": ("distil", dict(
        env_kwargs={"terrain": "train", "proprioception": True, "privileged": True},
        eval_env_kwargs={"terrain": "standard"}, eval_also_terrains=("heldout",), reward="shaped",
        total_steps=None, eval_every=None, checkpoint_every=None, checkpoint_every_s=300, eval_episodes=30,
        eval_seed=10_000_000, log_every=500, torch_threads=1,
        **{"agent.student.iterations": 3, "agent.teacher.network.actor_privileged_drop": OBSTACLE_FIELDS})),
    # `teacher-student-noparams` on flights up and down (`flights-train`, 400-step episodes), the hand-over judged
    # per direction and only once the teacher's deterministic policy climbs 20 fresh held-out flights up (150
    # steps, as they are scored) and down at 0.95 without a flip; each round scored on 30 held-out flights down
    # and 30 up, `best.pt` the best on the worse. Made for a robot of the user's (`--robot`): on the Markhor the
    # teacher's training window said 0.9 where it climbed 0.85 held out (docs/robots.md).
    "teacher-student-flights": ("distil", dict(
        env_id="flipper_rl/FlipperTerrain-v0",
        env_kwargs={"terrain": "flights-train", "proprioception": True, "privileged": True},
        eval_env_kwargs={"terrain": "stairs-down-heldout"}, eval_also_terrains=("heldout",), reward="shaped",
        total_steps=None, eval_every=None, checkpoint_every=None, checkpoint_every_s=300, eval_episodes=30,
        eval_seed=10_000_000, log_every=500, torch_threads=1,
        **{"agent.student.iterations": 3, "agent.teacher.network.actor_privileged_drop": OBSTACLE_FIELDS,
           "agent.switch_per_kind": True, "agent.switch_eval_terrains": ("heldout", "stairs-down-heldout"),
           "agent.switch_eval_success": 0.95})),
    # `teacher-student` on every terrain kind, evaluated on the mixed course (docs/results.md).
    "teacher-student-multi": ("distil", _TEACHER_STUDENT_MULTI),
    # `teacher-student-multi` with the hand-over judged per terrain kind (each kind's last 20 training
    # episodes at 0.9), so that the easy kinds cannot hand over a teacher that fails the mixed courses.
    "teacher-student-multi-kinds": ("distil", {**_TEACHER_STUDENT_MULTI, "agent.teacher_steps": 150_000,
                                               "agent.switch_per_kind": True}),
    # `teacher-student-multi-kinds` whose teacher leaves the obstacle's parameters unread and hands over only once
    # its deterministic policy passes 20 fresh held-out episodes of every kind at 0.9 without a flip (its
    # training window said 0.9 where held-out flights up were at 0.47-0.58: docs/results.md); the students'
    # rounds scored on 10 random held-out mixed courses and 10 held-out flights up, best.pt the best on the worse
    # (on the one `mixed` preset course every round of seed 1 scored 10 of 10 and the first, 0.75 on 100 held-out
    # courses, was kept over the sixth, 0.9x).
    "teacher-student-multi-checked": ("distil", {
        **_TEACHER_STUDENT_MULTI, "agent.teacher_steps": 150_000, "agent.switch_per_kind": True,
        "agent.teacher.network.actor_privileged_drop": OBSTACLE_FIELDS, "eval_episodes": 10,
        "eval_env_kwargs": {"terrain": "mixed-heldout"}, "eval_also_terrains": ("heldout",),
        "agent.switch_eval_terrains": ("heldout", "stairs-down-heldout", "curb-heldout", "ramp-heldout",
                                       "mixed-heldout")}),
    "finetune": ("td3", _FINETUNE),
    # `finetune` with the Q-filter on its BC term, twice the exploration noise and in-run evaluations
    # on the training flights (docs/results-history.md: two tries, both collapse).
    "finetune-qf": ("td3", {**_FINETUNE, "bc_q_filter": True, "exploration_std": 0.1,
                            "eval_env_kwargs": {"terrain": "train"}, "eval_every": 2500, "eval_episodes": 20}),
    # `finetune` for the passenger's ride: TD3+BC from pretrained-passenger with the comfort reward, on
    # tracked-chair-cushion with the passenger drawn per episode (40-120 kg, training half), at the 1.25 ms
    # physics step where the seat's figures converge (docs/comfort.md).
    "finetune-comfort": ("td3", {**_FINETUNE, "init_policy": "pretrained-passenger", "total_steps": 12_000,
                                 "env_kwargs": {"terrain": "train", "proprioception": True, "privileged": True,
                                                "robot": "tracked-chair-cushion", "randomization": "passenger:train",
                                                "physics_dt_s": 0.00125},
                                 "eval_env_kwargs": {"terrain": "standard", "robot": "tracked-chair-cushion",
                                                     "passenger_kg": 80.0, "physics_dt_s": 0.00125},
                                 "reward": "comfort", "eval_every": 3000}),
    # `finetune-comfort` with the chair's speed lever, on flights up and down: TD3+BC from the `climb-comfort`
    # student (its last round, committed in docs/comfort/climb-comfort-run/; run from the repository root).
    "finetune-comfort-speed": ("td3", {**_FINETUNE, "env_id": "flipper_rl/FlipperTerrain-v0",
                                       "init_policy": "docs/comfort/climb-comfort-run/student.pt",
                                       "total_steps": 30_000, "eval_every": 5000,
                                       "env_kwargs": {"terrain": "flights-train", "proprioception": True,
                                                      "privileged": True, "robot": "tracked-chair-cushion",
                                                      "randomization": "passenger:train",
                                                      "actions": ["flippers", "speed"], "physics_dt_s": 0.00125},
                                       "eval_env_kwargs": {"terrain": "standard", "passenger_kg": 80.0,
                                                           "randomization": None},
                                       "reward": "comfort"}),
    # The passenger chair's teacher (the comment above _CARRY_TEACHER): docs/guard.md.
    "carry-teacher": ("sac-lag", _CARRY_TEACHER),
    # `carry-teacher` with the passenger drawn from the whole 40-120 kg range (`passenger`, split `all`): the
    # training half of `passenger:train` holds 40-60 and 80-100 kg only, so that teacher never carried the
    # 100-120 kg passengers it is judged with (docs/guard.md). Held out stay the terrain and the seeds.
    "carry-teacher-all": ("sac-lag", {**_CARRY_TEACHER, "env_kwargs": {**_CARRY_TEACHER["env_kwargs"],
                                                                       "randomization": "passenger"},
                                      "total_steps": 300_000}),
    # The passenger chair's camera student: DAgger from the `carry-teacher` (seed 0 at 500k env steps, its best
    # snapshot committed in docs/guard/carry-teacher-s0/; run from the repository root) under the training half
    # of the `full` randomisation (friction, servos, belt speed, action delay, sensor noise and the passenger),
    # acting on every lever (docs/guard.md).
    "carry-student": ("dagger", dict(
        env_id="flipper_rl/PassengerChair-v0", env_kwargs=_CARRY_STUDENT_ENV,
        eval_env_kwargs=_CARRY_TEACHER["eval_env_kwargs"],
        expert="docs/guard/carry-teacher-s0/best-500k.pt", total_steps=None, eval_every=None, checkpoint_every=None,
        checkpoint_every_s=300, eval_episodes=5, eval_seed=10_000_000, torch_threads=1, iterations=10,
        episodes_per_iteration=24, standard_fraction=0.0, capacity=400_000)),
    # The same student with a memory: DAgger into a recurrent camera actor (one frame per camera per step, an
    # LSTM), as the best feed-forward recipe (48 episodes and 2 epochs a round, a 2 px shift): the front camera
    # sees the same level floor for the last 0.4 m before a descent's edge, where the teacher slows
    # (docs/carry-mixed.md, rdagger's docstring); windows of 16 steps after a 16-step (4 s) burn-in.
    "carry-student-recurrent": ("rdagger", dict(
        env_id="flipper_rl/PassengerChair-v0", env_kwargs=_CARRY_STUDENT_ENV,
        eval_env_kwargs=_CARRY_TEACHER["eval_env_kwargs"],
        expert="docs/guard/carry-teacher-s0/best-500k.pt", total_steps=None, eval_every=None, checkpoint_every=None,
        checkpoint_every_s=300, eval_episodes=5, eval_seed=10_000_000, torch_threads=1, iterations=10,
        episodes_per_iteration=48, epochs_per_iteration=2, augment_shift_px=2, standard_fraction=0.0,
        capacity=400_000, num_envs=1, burn_in=16, train_len=16)),
    # The camera student fine-tuned by RL under its teacher's constraint: TD3+BC with a Lagrange multiplier on the
    # safety cost (`td3-lag`), the asymmetric critic on the privileged state, every lever, the comfort reward,
    # the training half of `full`; lambda starts where the teacher's sat (its cap, 10). From the 2 px student
    # (seed 1, committed in docs/guard/students/carry-student-aug_s1/; run from the repository root); docs/carry.md.
    "carry-finetune": ("td3-lag", dict(
        env_id="flipper_rl/PassengerChair-v0", env_kwargs=_CARRY_STUDENT_ENV,
        eval_env_kwargs=_CARRY_TEACHER["eval_env_kwargs"],
        init_policy="docs/guard/students/carry-student-aug_s1/student.pt", reward="comfort", bc_alpha=0.2,
        actor_lr=1e-5, actor_delay_updates=5000, asymmetric_critic=True, critic_depth=False, vector_dim=32,
        hidden=(256, 256), exploration_std=0.05, random_warmup=False, batch_size=128, buffer_size=200_000,
        learning_starts=2000, n_step=3, updates_per_step=0.5, cost_limit=1.0, lambda_lr=0.01, lambda_init=10.0,
        lambda_max=10.0, total_steps=100_000, eval_every=20_000, eval_episodes=10, eval_seed=10_000_000,
        checkpoint_every=None, checkpoint_every_s=300, log_every=1000, num_envs=1, torch_threads=1)),
    "scratch": ("sac", _SCRATCH),
    # `scratch` with 3-step returns, one env and a 20k-step budget (docs/results.md).
    "scratch-fast": ("sac", dict(_SCRATCH, n_step=3, num_envs=1, total_steps=20_000)),
    # The recurrent counterpart of `scratch`: recurrent SAC with an LSTM actor on one depth frame per
    # camera per step, one env (docs/benchmark.md, `rsac-lstm`).
    "recurrent": ("rsac", dict(env_kwargs={"terrain": "train", "proprioception": True, "privileged": True},
                               eval_env_kwargs={"terrain": "standard"}, reward="shaped", critic_depth=False,
                               conv_filters=(8, 16), vector_dim=32, hidden=(128, 128), buffer_size=100_000,
                               learning_starts=2000, total_steps=400_000, eval_every=5000, eval_episodes=5,
                               checkpoint_every=None, checkpoint_every_s=600, log_every=500, num_envs=1,
                               torch_threads=1)),
}
"""name -> (algorithm, field overrides by field name); applied on the algorithm's defaults."""
