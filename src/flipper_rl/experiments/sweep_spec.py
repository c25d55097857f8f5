"""A sweep spec (``flipper-rl sweep SPEC``): its format, parsed and checked in one pass.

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

:func:`load_sweep` checks the whole spec in one pass before anything is written or started (the
runs themselves: :func:`~flipper_rl.experiments.sweep_checks.check_runs`): the types of every key,
the names against their registries (terrains, env ids, presets, algorithms), every run's config,
the envs it trains and is scored on (each built once), duplicates (two runs in one directory) and
emptiness, and the run directories already there (one of another kind of run, or a checkpoint the
spec's config cannot resume). A sweep that cannot run all its runs starts none; the refusal is one
line naming the bad value and what is allowed. Seeds and torch threads are the sweep's
(``seeds``, ``threads_per_run``), not a run's ``set``.

The sweep itself (Ray, the final evaluations) is :mod:`flipper_rl.experiments.sweep`.
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path
from typing import Any

from flipper_rl.experiments.sweep_checks import check_runs
from flipper_rl.experiments.sweep_run import Sweep, SweepRun, one_line
from flipper_rl.validation import show

SWEEP_KEYS = {"seeds", "terrains", "cpus_per_run", "threads_per_run", "eval_episodes", "eval_terrains"}
RUN_KEYS = {"name", "preset", "algo", "sb3", "set", "cpus"}
SWEEP_SETS = {"seed": "[sweep] seeds", "torch_threads": "[sweep] threads_per_run"}
"""Config fields the sweep sets for every run (a run's ``set`` of them would be overwritten)."""
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
"""A run setting's name: the start of its directories' names (short, and safe on any filesystem)."""
MAX_SEED = 2**31 - 1
"""The largest seed every kind of run takes (SB3 baselines: 2**31 - 1)."""


# --- the spec --------------------------------------------------------------------------------
def _table(where: str, value: Any, allowed: set[str]) -> dict[str, Any]:
    """A TOML table of the spec with only ``allowed`` keys."""
    if not isinstance(value, dict):
        raise ValueError(f"{where}={show(value)} is not a table; allowed: a table of {', '.join(sorted(allowed))}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")
    return value


def _whole(where: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{where}={show(value)}; allowed: a whole number {lo}-{hi}")
    return value


def _cpus(where: str, value: Any) -> float:
    """A run's Ray CPUs: a number > 0 (a cluster may have many more than this machine)."""
    if isinstance(value, bool) or not (isinstance(value, int | float) and 0 < value <= (os.cpu_count() or 1) * 64):
        raise ValueError(f"{where}={show(value)}; allowed: a number > 0")
    return float(value)


def _distinct(where: str, value: Any, ok, one: str, many: str) -> list[Any]:
    """A non-empty list of distinct values each passing ``ok`` (``one`` of them; a list of ``many``):
    one run, so one directory, per entry."""
    if not isinstance(value, list) or not value:
        raise ValueError(f"{where}={show(value)}; allowed: a non-empty list of {many}")
    for item in value:
        if not ok(item):
            raise ValueError(f"{where}: {show(item)} is not {one}")
    seen: list[Any] = []
    for item in value:
        if item in seen:
            raise ValueError(f"{where}={show(value)}: {show(item)} is there twice (two runs would share one "
                             "directory); allowed: each once")
        seen.append(item)
    return value


def _terrain_names() -> dict[str, Any]:
    from flipper_rl.sim.terrain.catalogue import TERRAINS

    return TERRAINS


def _is_terrain(value: Any) -> bool:
    return isinstance(value, str) and value in _terrain_names()


def _read_spec(path: Path) -> dict[str, Any]:
    try:
        text = path.read_bytes().decode()
    except FileNotFoundError:
        raise FileNotFoundError(f"sweep spec {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"sweep spec {path}: cannot be read ({one_line(exc)})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"sweep spec {path}: not valid TOML ({one_line(exc)})") from None


def _entry(i: int, entry: Any, names: dict[str, int], cpus: float) -> tuple[dict[str, Any], float]:
    """One ``[[runs]]`` table, its keys and their types checked (its config is built later)."""
    where = f"[[runs]] #{i + 1}"
    entry = _table(where, entry, RUN_KEYS)
    name = entry.get("name")
    if not (isinstance(name, str) and NAME.fullmatch(name)):
        raise ValueError(f"{where}: name={show(name)}; allowed: 1-64 letters, digits, - and _ (starting with a "
                         "letter or digit)")
    # casefold: on a case-insensitive filesystem "A" and "a" would be one directory
    if name.casefold() in names:
        raise ValueError(f"{where}: name={name!r} is the name of [[runs]] #{names[name.casefold()] + 1}; "
                         "allowed: a name no other run has")
    names[name.casefold()] = i
    where = f"[[runs]] {name!r}"
    for key in ("preset", "algo", "sb3"):
        if key in entry and not isinstance(entry[key], str):
            raise ValueError(f"{where}: {key}={show(entry[key])} is not a name")
    if "sb3" in entry and ("preset" in entry or "algo" in entry):
        raise ValueError(f"{where}: sb3={entry['sb3']!r} with {'preset' if 'preset' in entry else 'algo'}; "
                         "allowed: sb3 alone (an SB3 baseline), or preset and/or algo (a run of this package)")
    sets = entry.get("set", {})
    if not isinstance(sets, dict):
        raise ValueError(f"{where}: set={show(sets)} is not a table; allowed: a table of config fields")
    for key, by in {**SWEEP_SETS, **({"algo": "the run's sb3"} if "sb3" in entry else {})}.items():
        if key in sets:  # the sweep's value would replace it without a word
            raise ValueError(f"{where}: set {key}={show(sets[key])}: the sweep sets it; allowed: {by}")
    return entry, _cpus(f"{where}: cpus", entry.get("cpus", cpus))


def load_sweep(spec_path: Path | str, out_dir: Path | str) -> Sweep:
    """Parse and check a whole spec; writes nothing, starts nothing.

    Every run's config is built here, and the envs it trains and is scored on, so a sweep that
    cannot run all its runs fails before Ray starts (:func:`check_runs`).

    Raises:
        ValueError: A key, value or run setting the spec or the config refuses (named, on one line).
        FileNotFoundError: No spec there.
    """
    path, out = Path(spec_path), Path(out_dir)
    data = _read_spec(path)
    _table(f"sweep spec {path}", data, {"sweep", "runs"})
    settings = _table("[sweep]", data.get("sweep", {}), SWEEP_KEYS)
    seeds = _distinct("[sweep] seeds", settings.get("seeds", [0]),
                      lambda s: isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= MAX_SEED,
                      f"a whole number 0-{MAX_SEED}", f"whole numbers 0-{MAX_SEED}")
    terrain = (_is_terrain, f"a terrain name; allowed: {', '.join(_terrain_names())}",
               "terrain names (flipper-rl terrains lists them)")
    terrains = _distinct("[sweep] terrains", settings["terrains"], *terrain) if "terrains" in settings else [None]
    cpus = _cpus("[sweep] cpus_per_run", settings.get("cpus_per_run", 1))
    threads = _whole("[sweep] threads_per_run", settings.get("threads_per_run", 1), 1, 256)
    episodes = _whole("[sweep] eval_episodes", settings.get("eval_episodes", 100), 0, 100_000)
    eval_terrains = tuple(_distinct("[sweep] eval_terrains", settings.get("eval_terrains", ["standard", "heldout"]),
                                    *terrain))
    entries = data.get("runs", [])
    if not isinstance(entries, list):
        raise ValueError(f"sweep spec {path}: runs={show(entries)}; allowed: [[runs]] tables")
    if not entries:
        raise ValueError(f"sweep spec {path}: no [[runs]]")
    names: dict[str, int] = {}
    checked = [_entry(i, entry, names, cpus) for i, entry in enumerate(entries)]
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is not a directory; allowed: a directory, or a path nothing is at")
    # Seed-major order (every setting's first seed, then every setting's second, ...): Ray starts
    # tasks in submission order, so a sweep stopped part way holds a whole table of one seed.
    runs = []
    for seed in seeds:
        for terrain in terrains:
            for entry, run_cpus in checked:
                name = entry["name"]
                label = name if terrain is None else f"{name}_{terrain}"
                runs.append(SweepRun(name, entry.get("preset"), entry.get("algo"), dict(entry.get("set", {})), seed,
                                     terrain, out / f"{label}_s{seed}", threads, episodes, eval_terrains,
                                     entry.get("sb3"), run_cpus))
    check_runs(runs)
    return Sweep(tuple(runs), cpus)
