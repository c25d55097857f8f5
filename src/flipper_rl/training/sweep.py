"""``flipper-rl sweep SPEC``: a grid of training runs (settings x seeds x terrains) as Ray tasks.

Each run is an ordinary run directory under the sweep directory, trained by the same
:func:`~flipper_rl.training.run.train` as ``flipper-rl train``; at its end it is evaluated and
``final_eval.json`` written (atomically): a run that has a readable one is done. A killed sweep
restarted with the same command skips done runs and resumes the others from their checkpoints, so
no run is done twice; a run that failed before its first checkpoint starts again with the spec as
it is now (a corrected spec is taken, not the config its failed try saved). On this machine a
local Ray is started in-process (nothing to set up), with a watchdog process that ends it if the
driver is killed; ``--address`` joins a cluster.

The spec, its format and its checks, are :mod:`flipper_rl.training.sweep_spec`.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from flipper_rl.storage import CONFIG, FINAL_EVAL, LAST, write_json
from flipper_rl.training.sweep_checks import one_line
from flipper_rl.training.sweep_watchdog import poke, start_watchdog, stop_watchdog
from flipper_rl.validation import show

if TYPE_CHECKING:
    from flipper_rl.training.sweep_spec import Sweep, SweepRun


# --- result files ----------------------------------------------------------------------------
def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def final_eval_problem(data: Any) -> str | None:
    """What is wrong with the contents of a ``final_eval.json`` (None: the shape :func:`run_one` writes)."""
    if not isinstance(data, dict):
        return f"not a JSON object but {show(data, 40)}"
    steps, wall, evals = data.get("steps"), data.get("wall_s"), data.get("eval")
    if not (isinstance(steps, int) and not isinstance(steps, bool) and steps >= 0):
        return f"steps={show(steps, 40)} is not a whole number >= 0"
    if not (_is_number(wall) and math.isfinite(wall) and wall >= 0):
        return f"wall_s={show(wall, 40)} is not a number >= 0"
    if not isinstance(evals, dict):
        return f"eval={show(evals, 40)} is not an object of terrain -> statistics"
    for terrain, stats in evals.items():
        if not isinstance(stats, dict):
            return f"eval[{terrain!r}]={show(stats, 40)} is not an object of statistics"
        for key, value in stats.items():
            if value is not None and not _is_number(value):
                return f"eval[{terrain!r}][{key!r}]={show(value, 40)} is not a number"
    return None


def read_final_eval(run_dir: Path | str) -> dict[str, Any] | None:
    """A sweep run's final evaluation, or None if it has none (yet).

    Raises:
        ValueError: A ``final_eval.json`` that cannot be read, is not JSON, or not of the shape
            :func:`run_one` writes, naming the file and what is wrong (one line).
    """
    path = Path(run_dir) / FINAL_EVAL
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_bytes().decode())
    except (OSError, ValueError) as exc:  # ValueError: JSONDecodeError and UnicodeDecodeError
        raise ValueError(f"{path}: not readable JSON ({one_line(exc)})") from None
    problem = final_eval_problem(data)
    if problem is not None:
        raise ValueError(f"{path}: {problem}")
    return data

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
    import ray
    from tqdm import tqdm

    watchdog = None if address else start_watchdog()
    try:
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:  # in-process local Ray with this machine's cores
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
            poke(watchdog)  # list Ray's processes now, not at the next rescan
        try:
            task = ray.remote(max_retries=0)(run_one)
            refs = [task.options(num_cpus=r.cpus).remote(r) for r in todo]
            pending = list(refs)
            with tqdm(total=len(pending), unit="run", disable=not progress, desc="sweep") as bar:
                while pending:
                    ready, pending = ray.wait(pending, num_returns=1)
                    try:
                        statuses.append(ray.get(ready[0]))
                    except ray.exceptions.RayTaskError as exc:  # one broken run must not stop the others
                        run = todo[refs.index(ready[0])]
                        statuses.append({"run": run.out.name, "status": f"failed: {exc.cause!r}"})
                        bar.write(f"sweep: run {run.out.name} failed ({exc.cause!r}); its directory is kept, "
                                  "and restarting the sweep retries it")
                    bar.update(1)
                    bar.set_postfix(last=statuses[-1]["run"])
        finally:
            ray.shutdown()
    finally:
        stop_watchdog(watchdog)
    return statuses
