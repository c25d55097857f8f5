"""``flipper-rl sweep SPEC``: a grid of training runs (settings x seeds x terrains) as Ray tasks.

Each run is an ordinary run directory under the sweep directory, trained by the same
:func:`~flipper_rl.training.run.train` as ``flipper-rl train``; at its end it is evaluated and
``final_eval.json`` written (atomically): a run that has a readable one is done. A killed sweep
restarted with the same command skips done runs and resumes the others from their checkpoints, so
no run is done twice; a run that failed before its first checkpoint starts again with the spec as
it is now (a corrected spec is taken, not the config its failed try saved). On this machine a
local Ray is started in-process (nothing to set up), with a watchdog process that ends it if the
driver is killed; ``--address`` joins a cluster.

The spec, its format and its checks, are :mod:`flipper_rl.experiments.sweep_spec`.
"""

from __future__ import annotations

import os
import sys
from typing import Any

from flipper_rl.experiments.ray_tasks import TaskFailure, run_tasks
from flipper_rl.experiments.sweep_run import Sweep, SweepRun, read_final_eval
from flipper_rl.storage import CONFIG, FINAL_EVAL, LAST, write_json


def run_one(run: SweepRun) -> dict[str, Any]:
    """Train (or resume) one run and evaluate it; a done run is skipped. Runs inside a Ray task."""
    if run.done:
        return {"run": run.out.name, "status": "skipped (done)"}
    from flipper_rl.agents.policies.load import controller_factory
    from flipper_rl.control.evaluation import evaluate

    cfg = run.config()
    if run.sb3 is not None:
        from flipper_rl.integrations.sb3.baseline import train_sb3

        summary = train_sb3(cfg, run.out)
        env_id, seed, algo = cfg.env_id, cfg.seed, summary["algo"]
        controller = summary["model"]
        factory = lambda s: controller  # noqa: E731
        needs = {k: v for k, v in cfg.env_kwargs.items() if k != "terrain"}  # the observation it was trained on
    else:
        from flipper_rl.training.run import train

        summary = train(cfg, run.out, resume=(run.out / CONFIG).is_file(), progress=False)
        env_id, seed, algo = cfg.env.env_id, cfg.loop.seed, cfg.algo
        factory, needs = (controller_factory(str(run.out / LAST), env_id) if run.eval_episodes else (None, {}))
    result: dict[str, Any] = {"run": run.out.name, "algo": algo, "seed": seed,
                              "steps": summary["steps"], "wall_s": summary["wall_s"], "eval": {}}
    if run.eval_episodes:
        flipper = env_id.startswith("flipper_rl/")
        for terrain in run.eval_terrains if flipper else (None,):
            kwargs = {**needs, **({"terrain": terrain} if terrain else {})}
            s, _ = evaluate(factory, run.eval_episodes, 0, kwargs, progress=False, env_id=env_id)
            result["eval"][terrain or env_id] = s
    write_json(run.out / FINAL_EVAL, result)
    return {"run": run.out.name, "status": "done", "steps": summary["steps"]}

def run_sweep(sweep: Sweep, address: str | None = None, progress: bool = True) -> list[dict[str, Any]]:
    """Run every run not done yet as a Ray task (local Ray unless ``address``); returns their statuses.

    Raises:
        ValueError: On a local Ray, a run that reserves more CPUs than this machine has (Ray would
            wait for them for ever); nothing is started.
    """
    todo = [r for r in sweep.runs if not r.done]
    statuses = [{"run": r.out.name, "status": "skipped (done)"} for r in sweep.runs if r.done]
    if not todo:
        return statuses
    if not address:
        cores = os.cpu_count() or 1
        big = [r.out.name for r in todo if r.cpus > cores]
        if big:
            raise ValueError(f"run(s) {', '.join(big)} reserve more CPUs than this machine's {cores}; "
                             f"allowed: cpus <= {cores}, or --address of a cluster that has them")
    for run in todo:
        try:
            read_final_eval(run.out)
        except ValueError as exc:
            print(f"sweep: {exc}; run {run.out.name} is evaluated again", file=sys.stderr)
    outcomes = run_tasks(run_one, todo, names=[f"run {r.out.name}" for r in todo], desc="sweep", unit="run",
                         address=address, cpus=[r.cpus for r in todo], progress=progress,
                         on_failure="; its directory is kept, and restarting the sweep retries it")
    for run, outcome in zip(todo, outcomes, strict=True):
        statuses.append({"run": run.out.name, "status": f"failed: {outcome.error!r}"}
                        if isinstance(outcome, TaskFailure) else outcome)
    return statuses
