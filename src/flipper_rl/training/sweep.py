"""``flipper-rl sweep SPEC``: a grid of training runs (settings x seeds x terrains) as Ray tasks.

A spec is a TOML file::

    [sweep]
    seeds = [0, 1]              # every run setting is trained once per seed
    terrains = ["train"]        # optional: the training env's terrain, one run per entry
    cpus_per_run = 1            # Ray CPUs each run reserves (2 runs share 2 cores)
    threads_per_run = 1         # torch threads of each run
    eval_episodes = 100         # the final evaluation of each run (0: none)
    eval_terrains = ["standard", "heldout"]   # flipper envs: the terrains it is scored on

    [[runs]]
    name = "ddpg-fast"          # the run directories are NAME_sSEED (NAME_TERRAIN_sSEED)
    preset = "fast"             # a preset, or algo = "td3"
    set = {total_steps = 20000} # any config field, as --set

    [[runs]]
    name = "two-envs"
    preset = "scratch"
    cpus = 2                    # optional: this run's Ray CPUs (a run with env subprocesses)
    set = {num_envs = 2}

    [[runs]]
    name = "sb3-ppo"
    sb3 = "PPO"                 # a Stable-Baselines3 baseline (PPO, SAC, TD3)
    set = {total_steps = 20000} # SB3Config fields (flipper_rl.integrations.sb3.baseline)

Each run is an ordinary run directory under the sweep directory, trained by the same
:func:`~flipper_rl.training.run.train` as ``flipper-rl train``; at its end it is evaluated and
``final_eval.json`` written (atomically): a run that has it is done. A killed sweep restarted with
the same command skips done runs and resumes the others from their checkpoints, so no run is done
twice. On this machine a local Ray is started in-process (nothing to set up); ``--address``
joins a cluster.
"""

from __future__ import annotations

import json
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flipper_rl.storage import CONFIG, LAST, write_json
from flipper_rl.training.config import RunConfig, make_config
from flipper_rl.training.overrides import replace_fields

FINAL_EVAL = "final_eval.json"
"""Written last by a sweep run: its final evaluation (the run is done)."""
SWEEP_KEYS = {"seeds", "terrains", "cpus_per_run", "threads_per_run", "eval_episodes", "eval_terrains"}
RUN_KEYS = {"name", "preset", "algo", "sb3", "set", "cpus"}


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: what to train, with which seed, where."""

    name: str
    preset: str | None
    algo: str | None
    overrides: dict[str, Any]
    seed: int
    terrain: str | None
    out: Path
    threads: int
    eval_episodes: int
    eval_terrains: tuple[str, ...]
    sb3: str | None = None
    cpus: float = 1.0
    """Ray CPUs the run reserves (the spec's ``cpus`` of the run, else ``cpus_per_run``)."""

    def config(self):
        """The run's config (a RunConfig, or an SB3Config for a baseline): its saved one once
        started, else built from the spec."""
        if self.sb3 is not None:
            from flipper_rl.integrations.sb3.baseline import SB3_CONFIG, sb3_config_from

            if (self.out / SB3_CONFIG).is_file():
                return sb3_config_from(json.loads((self.out / SB3_CONFIG).read_text()))
            cfg = sb3_config_from({**self.overrides, "algo": self.sb3, "seed": self.seed,
                                   "torch_threads": self.threads})
            if self.terrain is not None:
                cfg.env_kwargs = {**cfg.env_kwargs, "terrain": self.terrain}
            return cfg
        if (self.out / CONFIG).is_file():
            return RunConfig.from_json(json.loads((self.out / CONFIG).read_text()))
        cfg = make_config(self.preset, self.algo, overrides={**self.overrides, "seed": self.seed,
                                                             "torch_threads": self.threads})
        if self.terrain is not None:
            cfg = replace_fields(cfg, {"env_kwargs": {**cfg.env.env_kwargs, "terrain": self.terrain}})
        return cfg

    @property
    def done(self) -> bool:
        return (self.out / FINAL_EVAL).is_file()


@dataclass(frozen=True)
class Sweep:
    """A parsed spec: its runs and how many CPUs each reserves."""

    runs: tuple[SweepRun, ...]
    cpus_per_run: float = 1.0
    """The default of the runs' ``cpus``."""
    extra: dict[str, Any] = field(default_factory=dict)


def _check_keys(where: str, got: dict, allowed: set[str]) -> None:
    unknown = sorted(set(got) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")


def _cpus(where: str, value: Any) -> float:
    """A run's Ray CPUs: a number > 0 (a cluster may have many more than this machine)."""
    if isinstance(value, bool) or not (isinstance(value, int | float) and 0 < value <= (os.cpu_count() or 1) * 64):
        raise ValueError(f"{where}={value!r}; allowed: a number > 0")
    return float(value)


def load_sweep(spec_path: Path | str, out_dir: Path | str) -> Sweep:
    """Parse and check a spec; every run's config is built once here, so a bad field fails before Ray starts.

    Raises:
        ValueError: A key, value or run setting the spec or the config refuses (named).
        FileNotFoundError: No spec there.
    """
    path, out = Path(spec_path), Path(out_dir)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"sweep spec {path}: not valid TOML ({exc})") from None
    _check_keys(f"sweep spec {path}", data, {"sweep", "runs"})
    settings = data.get("sweep", {})
    _check_keys("[sweep]", settings, SWEEP_KEYS)
    seeds = settings.get("seeds", [0])
    if not (isinstance(seeds, list) and seeds and all(isinstance(s, int) and s >= 0 for s in seeds)):
        raise ValueError(f"[sweep] seeds={seeds!r}; allowed: a non-empty list of whole numbers >= 0")
    terrains = settings.get("terrains", [None])
    cpus = settings.get("cpus_per_run", 1)
    threads = settings.get("threads_per_run", 1)
    episodes = settings.get("eval_episodes", 100)
    eval_terrains = tuple(settings.get("eval_terrains", ["standard", "heldout"]))
    cpus = _cpus("[sweep] cpus_per_run", cpus)
    if not (isinstance(threads, int) and 1 <= threads <= 256):
        raise ValueError(f"[sweep] threads_per_run={threads!r}; allowed: a whole number 1-256")
    if not (isinstance(episodes, int) and 0 <= episodes <= 100_000):
        raise ValueError(f"[sweep] eval_episodes={episodes!r}; allowed: a whole number 0-100000")
    entries = data.get("runs", [])
    if not entries:
        raise ValueError(f"sweep spec {path}: no [[runs]]")
    names: set[str] = set()
    run_cpus: dict[str, float] = {}
    for i, entry in enumerate(entries):
        _check_keys(f"[[runs]] #{i + 1}", entry, RUN_KEYS)
        name = entry.get("name")
        if not (isinstance(name, str) and name.replace("-", "").replace("_", "").isalnum()) or name in names:
            raise ValueError(f"[[runs]] #{i + 1}: name={name!r}; allowed: a new name of letters, digits, - and _")
        names.add(name)
        run_cpus[name] = _cpus(f"[[runs]] {name!r}: cpus", entry.get("cpus", cpus))
    # Seed-major order (every setting's first seed, then every setting's second, ...): Ray starts
    # tasks in submission order, so a sweep stopped part way holds a whole table of one seed.
    runs = []
    for seed in seeds:
        for terrain in terrains:
            for entry in entries:
                name = entry["name"]
                label = name if terrain is None else f"{name}_{terrain}"
                run = SweepRun(name, entry.get("preset"), entry.get("algo"), dict(entry.get("set", {})), seed,
                               terrain, out / f"{label}_s{seed}", threads, episodes, eval_terrains, entry.get("sb3"),
                               run_cpus[name])
                try:
                    run.config()
                except (ValueError, TypeError) as exc:
                    raise ValueError(f"[[runs]] {name!r} (seed {seed}, terrain {terrain}): {exc}") from None
                runs.append(run)
    return Sweep(tuple(runs), cpus)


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
    """Run every run not done yet as a Ray task (local Ray unless ``address``); returns their statuses."""
    import ray
    from tqdm import tqdm

    todo = [r for r in sweep.runs if not r.done]
    statuses = [{"run": r.out.name, "status": "skipped (done)"} for r in sweep.runs if r.done]
    if not todo:
        return statuses
    if address:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    else:  # in-process local Ray with this machine's cores
        ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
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
    return statuses
