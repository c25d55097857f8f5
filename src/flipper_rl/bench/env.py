"""Benchmark of the environment's speed against its physics alone.

The workload is the scripted controller climbing the ``standard`` flight.

``efficiency`` = env control steps/s / physics-only control steps/s, where
"physics only" advances the same model by the same simulated time per control
step with ``mj_step`` and nothing else (no sensors, no observation, no
reward). Both run on one core (the process is pinned to one CPU where the OS
allows it) and in interleaved repeats, best of each taken, because this
machine's speed drifts by +-20 % over seconds.
"""

from __future__ import annotations

import os
import time

import gymnasium as gym
import mujoco
import numpy as np

from flipper_rl import ENV_ID, MAX_EPISODE_STEPS
from flipper_rl.control.reference import ScriptedController
from flipper_rl.envs.runahead import DEFAULT_LAG
from flipper_rl.training.collect import STEP_INFO_KEYS, VECTOR_ENVS, vector_envs
from flipper_rl.validation import check_choice, check_number


def _pin_one_core() -> bool:
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        return True
    except (AttributeError, OSError):
        return False


def _climb_actions(env, steps: int, seed: int) -> np.ndarray:
    """Actions of the scripted controller climbing ``standard``, episode after episode.

    Replaying them open loop reproduces the same climbs (the simulation is
    deterministic for a given seed), so the benchmark times real stair
    climbing, contacts and all, and no controller code.
    """
    controller = ScriptedController()
    actions = []
    obs, _ = env.reset(seed=seed)
    k = 0
    while len(actions) < steps:
        a = controller.act(obs, env)
        actions.append(a)
        obs, _, term, _, _ = env.step(a)
        k += 1
        if term or k == MAX_EPISODE_STEPS:
            obs, _ = env.reset(seed=seed)
            k = 0
    return np.array(actions, dtype=np.float32)


def bench_env(steps: int = 600, repeats: int = 5, seed: int = 0, physics_dt_s: float | None = None,
              robot: str | None = None, robot_map: str | None = None) -> dict:
    """Measure env and physics-only control steps per second.

    Args:
        steps: Control steps per timed block (episodes restart as needed, reset time excluded).
        repeats: Interleaved env / physics blocks; the best of each is reported.
        seed: Seed of the env and of the random actions.
        physics_dt_s: Physics timestep; the env's default when None.
        robot: Robot preset or file (the env's default when None).
        robot_map: The map file of a URDF or xacro ``robot``.

    Returns:
        A dict with ``env_steps_per_s``, ``physics_steps_per_s``, ``efficiency`` and the setting.
    """
    pinned = _pin_one_core()
    kwargs = {} if physics_dt_s is None else {"physics_dt_s": physics_dt_s}
    if robot is not None:
        kwargs["robot"] = robot
    if robot_map is not None:
        kwargs["robot_map"] = robot_map
    env = gym.make(ENV_ID, **kwargs).unwrapped
    actions = _climb_actions(env, steps, seed)

    # The physics-only run replays the env run's episodes: same start states, same
    # actions, restarted at the same steps, so both simulate the same motions.
    starts: list[int] = []

    def run_env() -> float:
        env.reset(seed=seed)
        starts.clear()
        starts.append(0)
        elapsed, k = 0.0, 0
        for i, a in enumerate(actions):
            t = time.perf_counter()
            _, _, term, _, _ = env.step(a)
            elapsed += time.perf_counter() - t
            k += 1
            if term or k == MAX_EPISODE_STEPS:
                env.reset(seed=seed)
                starts.append(i + 1)
                k = 0
        return steps / elapsed

    def run_physics() -> float:
        env.reset(seed=seed)
        m, d, n = env.model, env.data, env.n_substeps
        start = mujoco.MjData(m)
        mujoco.mj_copyData(start, m, d)
        restart = set(starts)
        elapsed = 0.0
        for i, a in enumerate(actions):
            if i in restart:
                mujoco.mj_copyData(d, m, start)
            t = time.perf_counter()
            d.ctrl[:] = a * (np.pi / 2)
            mujoco.mj_step(m, d, nstep=n)
            elapsed += time.perf_counter() - t
        return steps / elapsed

    env_rates, phys_rates = [], []
    run_env()  # warm-up, and records the episode starts the physics run replays
    for i in range(repeats):
        if i % 2 == 0:
            env_rates.append(run_env())
            phys_rates.append(run_physics())
        else:
            phys_rates.append(run_physics())
            env_rates.append(run_env())
    env_best, phys_best = max(env_rates), max(phys_rates)
    return {
        "env_steps_per_s": round(env_best, 1),
        "physics_steps_per_s": round(phys_best, 1),
        "efficiency": round(env_best / phys_best, 3),
        "physics_dt_s": env.physics_dt_s,
        "substeps_per_control_step": env.n_substeps,
        "steps_per_block": steps,
        "repeats": repeats,
        "pinned_to_one_core": pinned,
    }


def bench_vector_env(num_envs: int = 2, steps: int = 300, repeats: int = 3, seed: int = 0,
                     info_keys: tuple[str, ...] | None = STEP_INFO_KEYS, robot: str | None = None,
                     kinds: tuple[str, ...] = VECTOR_ENVS, robot_map: str | None = None,
                     lag: int = DEFAULT_LAG) -> dict:
    """Env steps per second of ``num_envs`` envs, in subprocesses, in threads in lockstep and in
    run-ahead threads, against one env in this process.

    All replay the scripted climb's actions (all sub-envs the same ones), in interleaved repeats
    (the order rotates each repeat), best of each. Nothing is pinned: the point is to use every
    core. The envs are built as a vectorised training run builds them
    (:func:`~flipper_rl.training.collect.vector_envs`; ``info_keys=None`` passes every info entry on),
    so this is the collection speed such a run can reach (learning not included). The lockstep kinds
    take one vector step at a time; ``runahead`` gets each env's whole sequence queued at once and its
    results are taken in the fixed order (env 0's step t, env 1's, ...), each env at most ``lag``
    steps ahead of that order (a training run acts on each env's last result: one step).

    Returns:
        ``single_env_steps_per_s``; per kind (``subprocess``, ``threads``, ``runahead``)
        ``{"steps_per_s"`` (all sub-envs together), ``"speedup"}``; ``speedup`` and ``best`` (the
        faster kind); ``num_envs``, ``lag``, ``cores``.

    Raises:
        ValueError: ``num_envs`` not a whole number >= 1, an unknown kind, or ``lag`` below 1.
    """
    if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
        raise ValueError(f"num_envs={num_envs!r} must be a whole number >= 1")
    for kind in kinds:
        check_choice("vector_env", kind, VECTOR_ENVS)
    lag = check_number("lag", lag, ge=1, le=1_000_000, integer=True)
    kwargs = {k: v for k, v in (("robot", robot), ("robot_map", robot_map)) if v is not None}
    single = gym.make(ENV_ID, **kwargs)
    actions = _climb_actions(single.unwrapped, steps, seed)
    vecs = {}

    def run_single() -> float:
        single.reset(seed=seed)
        t = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = single.step(a)
            if term or trunc:
                single.reset(seed=seed)
        return steps / (time.perf_counter() - t)

    def run_vector(kind: str) -> float:
        vec = vecs[kind]
        vec.reset(seed=[seed + i for i in range(num_envs)])
        t = time.perf_counter()
        for a in actions:
            vec.step(np.repeat(a[None], num_envs, axis=0))
        return steps * num_envs / (time.perf_counter() - t)

    def run_ahead() -> float:
        vec = vecs["runahead"]
        vec.reset(seed=[seed + i for i in range(num_envs)])
        t = time.perf_counter()
        for i in range(num_envs):
            for a in actions:
                vec.send(i, a)  # queued: each thread steps on alone, held back only by the bound
        for _ in actions:
            for i in range(num_envs):
                vec.recv(i)
        return steps * num_envs / (time.perf_counter() - t)

    try:
        for kind in kinds:
            vecs[kind] = vector_envs(lambda: gym.make(ENV_ID, **kwargs), num_envs, kind, info_keys=info_keys,
                                     lag=lag)
        runs = {"single": run_single, **{kind: (lambda k=kind: run_vector(k)) for kind in kinds}}
        if "runahead" in runs:
            runs["runahead"] = run_ahead
        for run in runs.values():
            run()  # warm-up: worker start, first models
        rates: dict[str, list[float]] = {name: [] for name in runs}
        names = list(runs)
        for i in range(repeats):
            for name in names[i % len(names):] + names[: i % len(names)]:
                rates[name].append(runs[name]())
    finally:
        for vec in vecs.values():
            vec.close()
        single.close()
    best_single = max(rates["single"])
    out: dict = {"single_env_steps_per_s": round(best_single, 1)}
    for kind in kinds:
        out[kind] = {"steps_per_s": round(max(rates[kind]), 1), "speedup": round(max(rates[kind]) / best_single, 3)}
    best = max(kinds, key=lambda k: out[k]["speedup"]) if kinds else None
    out.update({"best": best, "speedup": out[best]["speedup"] if best else None, "num_envs": num_envs, "lag": lag,
                "info_keys": None if info_keys is None else list(info_keys),
                "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()})
    return out
