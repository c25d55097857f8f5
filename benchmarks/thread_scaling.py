"""How far do threads scale the env on this machine? (issue 22, target 3: where the time goes)

Run: .venv/bin/python benchmarks/thread_scaling.py [--steps 200] [--repeats 3] [--json FILE]

Three workloads, each timed with one env in this thread and with two envs in two threads, in
interleaved repeats (best of each):

- ``mj_step``: MuJoCo's physics alone (the control step's substeps in one call, which releases the GIL);
- ``env.step``: the whole env step, free-running (each thread steps its own env, never waiting for
  the other);
- ``ThreadedVectorEnv``: the two envs in lockstep, as a training run steps them (both start a step
  together; the slower one's end is the step's end; observations batched in this thread);
- ``RunAheadVectorEnv``: the two envs in run-ahead threads (``vector_env="runahead"``), every action
  queued at once, the results taken in the fixed order env 0, env 1, ..., each env at most ``lag``
  (default 4) steps ahead of that order.

Actions are zero (the robot drives straight at the first riser and climbs with flat flippers):
the same work in both envs, so the figures measure the threads, not the terrain.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

from flipper_rl import ENV_ID
from flipper_rl.envs.runahead import RunAheadVectorEnv
from flipper_rl.envs.threaded import ThreadedVectorEnv


def _in_threads(work, envs) -> float:
    threads = [threading.Thread(target=work, args=(env,)) for env in envs]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    n, zero = args.steps, np.zeros(2, np.float32)
    envs = [gym.make(ENV_ID) for _ in range(2)]
    raw = [e.unwrapped for e in envs]

    def physics(env) -> None:
        for _ in range(n):
            mujoco.mj_step(env.model, env.data, nstep=env.n_substeps)

    def stepping(env) -> None:
        for _ in range(n):
            env.step(zero)

    def reset() -> None:
        for i, e in enumerate(envs):
            e.reset(seed=i)

    rates: dict[str, dict[str, list[float]]] = {w: {"one": [], "two": []} for w in (
        "mj_step", "env.step", "ThreadedVectorEnv", "RunAheadVectorEnv")}
    vec = ThreadedVectorEnv([lambda: gym.make(ENV_ID)] * 2)
    ahead = RunAheadVectorEnv([lambda: gym.make(ENV_ID)] * 2)
    try:
        for _ in range(args.repeats + 1):  # the first round warms up and is dropped
            for name, work, targets in (("mj_step", physics, raw), ("env.step", stepping, envs)):
                reset()
                t0 = time.perf_counter()
                work(targets[0])
                rates[name]["one"].append(n / (time.perf_counter() - t0))
                reset()
                rates[name]["two"].append(2 * n / _in_threads(work, targets))
            reset()
            t0 = time.perf_counter()
            stepping(envs[0])
            rates["ThreadedVectorEnv"]["one"].append(n / (time.perf_counter() - t0))
            vec.reset(seed=[0, 1])
            t0 = time.perf_counter()
            for _ in range(n):
                vec.step(np.zeros((2, 2), np.float32))
            rates["ThreadedVectorEnv"]["two"].append(2 * n / (time.perf_counter() - t0))
            reset()
            t0 = time.perf_counter()
            stepping(envs[0])
            rates["RunAheadVectorEnv"]["one"].append(n / (time.perf_counter() - t0))
            ahead.reset(seed=[0, 1])
            t0 = time.perf_counter()
            for i in range(2):
                for _ in range(n):
                    ahead.send(i, zero)
            for _ in range(n):
                ahead.recv(0)
                ahead.recv(1)
            rates["RunAheadVectorEnv"]["two"].append(2 * n / (time.perf_counter() - t0))
    finally:
        vec.close()
        ahead.close()
        for e in envs:
            e.close()
    rows = []
    for name, r in rates.items():
        one, two = max(r["one"][1:]), max(r["two"][1:])
        rows.append({"workload": name, "one_thread_steps_per_s": round(one, 1),
                     "two_threads_steps_per_s": round(two, 1), "speedup": round(two / one, 3)})
        print(json.dumps(rows[-1]), flush=True)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"steps": n, "repeats": args.repeats, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
