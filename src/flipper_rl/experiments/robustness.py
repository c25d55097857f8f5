"""Robustness matrix: every controller on every cell (a terrain and env keywords), on paired seeds.

Every (controller, cell) pair runs the same seeds ``seed .. seed + episodes - 1``, so two entries of
the matrix differ only by the controller or the cell, never by the draws. The episodes run in
chunks through :func:`~flipper_rl.control.evaluation.evaluate_env` (the one episode loop); each
finished chunk is written at once under ``OUT/chunks/<controller>/<cell>/<first_seed>.json``, so a
run that is stopped resumes where it was, and ``OUT/spec.json`` refuses a resume with other
arguments. Results: ``matrix.json``, ``matrix.md`` and ``matrix.png`` in ``OUT``.

Chunks run as Ray tasks (:func:`~flipper_rl.experiments.ray_tasks.run_tasks`, as sweeps do: a local
Ray, whose processes end with a killed driver, or a cluster's), or one after the other in this process
with ``workers=1``; a chunk's seeds are its own either way, so the matrix is the same.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from flipper_rl.control.evaluation import EpisodeResult, evaluate_env
from flipper_rl.experiments.ray_tasks import TaskFailure, run_tasks
from flipper_rl.experiments.robustness_cells import (  # noqa: F401  (re-exported: the matrix's cells)
    MATRICES,
    PASSENGERS,
    Cell,
    check_cells,
    grid,
    on_robot,
    passenger_cells,
    resolve_matrix,
)
from flipper_rl.experiments.robustness_report import aggregate, plain, write_json_file, write_reports
from flipper_rl.storage import CheckpointError, RunDirError
from flipper_rl.training.rundir import refuse_run_dirs
from flipper_rl.validation import check_typed, with_needs

FORMAT = "flipper_rl.robustness"
VERSION = 1
@dataclasses.dataclass(frozen=True)
class _Chunk:
    controller: str
    cell: Cell
    first_seed: int
    episodes: int
    path: Path
    allow_robot_mismatch: bool = False


_FACTORIES: dict[tuple, tuple] = {}
"""(controller, env id, robot, its map, allow mismatch) -> controller_factory's answer, per process: a policy
loads once."""


def _factory(controller: str, env_id: str, env_kwargs: dict, allow_robot_mismatch: bool = False) -> tuple:
    """controller_factory for a cell (deployed_factory for an exported model): a learned policy is
    checked against the cell's robot (``env_kwargs``' ``robot``, and ``robot_map`` for a URDF)."""
    from flipper_rl.agents.policies.load import controller_factory

    robot, robot_map = env_kwargs.get("robot"), env_kwargs.get("robot_map")
    key = (controller, env_id, str(robot), str(robot_map), allow_robot_mismatch)
    if key not in _FACTORIES:  # an exported model runs through the deploy runtime, a +guard name behind the guard
        _FACTORIES[key] = controller_factory(controller, env_id, robot, allow_robot_mismatch, robot_map)
    return _FACTORIES[key]


def _run_chunk_in_worker(chunk: _Chunk) -> list[dict]:
    """:func:`_run_chunk` in a Ray worker."""
    try:
        import torch
    except ImportError:
        pass
    else:  # one episode at a time per process: more intra-op threads only fight the other workers
        torch.set_num_threads(1)
    return _run_chunk(chunk)


def _run_chunk(chunk: _Chunk) -> list[dict]:
    """Run one chunk's episodes, write its file and return its rows."""
    import gymnasium as gym

    factory, needs = _factory(chunk.controller, chunk.cell.env_id, chunk.cell.env_kwargs, chunk.allow_robot_mismatch)
    env = gym.make(chunk.cell.env_id, terrain=chunk.cell.terrain,
                   **with_needs(needs, chunk.cell.env_kwargs, f"cell {chunk.cell.name!r}"))
    try:
        _, results = evaluate_env(env, factory(chunk.first_seed), chunk.episodes, chunk.first_seed)
    finally:
        env.close()
    # through JSON, so a fresh run and a resumed one aggregate the very same values
    rows = json.loads(json.dumps(plain([dataclasses.asdict(r) for r in results], "episode results")))
    write_json_file(chunk.path, {"controller": chunk.controller, "cell": chunk.cell.name,
                             "first_seed": chunk.first_seed, "results": rows}, "robustness chunk")
    return rows


def _finished(chunk: _Chunk) -> list[dict] | None:
    """The rows of a chunk already on disk, None if it is missing or not this chunk's."""
    try:
        rows = json.loads(chunk.path.read_text())["results"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    seeds = list(range(chunk.first_seed, chunk.first_seed + chunk.episodes))
    return rows if isinstance(rows, list) and [r.get("seed") for r in rows] == seeds else None


def _check_inputs(cells: tuple[Cell, ...], controllers: Sequence[str],
                  allow_robot_mismatch: bool = False) -> dict[str, str]:
    """Folder of each controller; every controller loads for every cell's env and every cell's env builds.

    Raises:
        ValueError: Naming the controller or cell and what is wrong.
    """
    import gymnasium as gym

    from flipper_rl.agents.policies.load import shipped_policies
    from flipper_rl.control.reference import REFERENCE_CONTROLLERS

    if isinstance(controllers, str) or not controllers or not all(isinstance(c, str) and c for c in controllers):
        raise ValueError(f"controllers={controllers!r} must be a non-empty list of names")
    if len(set(controllers)) < len(controllers):
        raise ValueError(f"controllers={list(controllers)!r} names a controller more than once")
    folders = {c: re.sub(r"[^A-Za-z0-9._=+-]", "_", c).strip("._") or "controller" for c in controllers}
    if len(set(folders.values())) < len(folders):
        raise ValueError(f"controllers={list(controllers)!r} holds names that share a folder")
    allowed = (f"{', '.join([*REFERENCE_CONTROLLERS, *shipped_policies()])}, a run directory, a checkpoint file "
               "or an exported policy directory")
    for controller in controllers:
        for cell in cells:
            try:
                _, needs = _factory(controller, cell.env_id, cell.env_kwargs, allow_robot_mismatch)
            except (FileNotFoundError, CheckpointError, ValueError, RuntimeError) as exc:
                raise ValueError(f"controller {controller!r}: {exc}; allowed: {allowed}") from None
            kwargs = with_needs(needs, cell.env_kwargs, f"cell {cell.name!r} (controller {controller!r})")
            try:
                gym.make(cell.env_id, terrain=cell.terrain, **kwargs).close()
            except (TypeError, ValueError) as exc:
                raise ValueError(f"cell {cell.name!r}: the env refuses its keywords {cell.env_kwargs}: {exc}") from None
    return folders


def _claim(out_dir: Path, spec: dict) -> None:
    """Write ``spec.json``, or check that the one there is ``spec`` (a resume).

    Raises:
        ValueError: ``out_dir`` holds a matrix made with other arguments, or chunks of an unknown one.
    """
    path = out_dir / "spec.json"
    if path.is_file():
        try:
            saved = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path} is unreadable ({exc}); give another out_dir") from None
        differ = sorted(k for k in set(saved) | set(spec) if saved.get(k) != spec.get(k))
        if differ:
            raise ValueError(f"{out_dir} holds a robustness matrix made with other arguments ({', '.join(differ)} "
                             "differ); rerun with the same arguments to resume it, or give another out_dir")
        return
    if (out_dir / "chunks").exists():
        raise ValueError(f"{out_dir} holds chunks but no spec.json: they cannot be told apart; give another out_dir")
    write_json_file(path, spec, "robustness spec")


def run_matrix(matrix: Sequence[Cell], controllers: Sequence[str], episodes: int, seed: int, out_dir: Path,
               workers: int = 2, chunk: int = 10, progress: bool = True, allow_robot_mismatch: bool = False,
               address: str | None = None) -> dict:
    """Run every (controller, cell) pair on seeds ``seed .. seed + episodes - 1`` and write the reports.

    Args:
        matrix: The cells (:data:`MATRICES` or :func:`resolve_matrix`).
        controllers: Names ``controller_factory`` takes (``scripted``, ``flat``, ``pretrained``, run dirs, ...)
            or exported policy directories (``flipper-rl export``).
        episodes: Episodes per pair (>= 1).
        seed: Seed of the first episode (>= 0).
        out_dir: Where the spec, the chunks and the reports go; finished chunks there are kept (a resume).
        workers: Chunks run at once, as Ray tasks (1 without ``address``: one after the other in this process).
        chunk: Episodes per chunk file (the unit of work and of resumption).
        progress: Show a progress bar over episodes.
        allow_robot_mismatch: Run learned policies on another robot than they were trained on.
        address: A Ray cluster to run the chunks on (None: a local Ray, when ``workers > 1``).

    Returns:
        What ``matrix.json`` holds: ``spec`` and one ``results`` entry per pair (controller-major).

    Raises:
        ValueError: A bad argument, controller or cell (naming it), an out_dir made with other arguments, or
            one that holds a run or a sweep's runs.
        StorageError: A file cannot be written.
        Exception: What a chunk raised, once the other chunks have run (theirs are kept: a rerun resumes).
    """
    cells = check_cells(matrix)
    episodes = check_typed("episodes", int, episodes, {"ge": 1})
    seed = check_typed("seed", int, seed, {"ge": 0})
    workers = check_typed("workers", int, workers, {"ge": 1, "le": 256})
    chunk = check_typed("chunk", int, chunk, {"ge": 1})
    out_dir = Path(out_dir)
    try:
        refuse_run_dirs(out_dir)  # the matrix's files would mix with a run's, and a resume could not tell them apart
    except RunDirError as exc:
        raise ValueError(f"out_dir: {exc}") from None
    controllers = list(controllers) if not isinstance(controllers, str) else controllers
    try:
        folders = _check_inputs(cells, controllers, allow_robot_mismatch)
        spec = {"format": FORMAT, "version": VERSION, "matrix": [c.to_json() for c in cells],
                "controllers": controllers, "episodes": episodes, "seed": seed, "chunk": chunk,
                "allow_robot_mismatch": allow_robot_mismatch,
                # chunks written by code whose EpisodeResult had other fields would aggregate unevenly
                "result_fields": [f.name for f in dataclasses.fields(EpisodeResult)]}
        _claim(out_dir, spec)
        rows = _run_chunks(cells, controllers, folders, episodes, seed, out_dir, workers, chunk, progress,
                           allow_robot_mismatch, address)
    finally:
        _FACTORIES.clear()  # a later call must reload a run dir that may have been retrained since
    results = [{"controller": c, "cell": cell.name, "label": cell.label or cell.name, "terrain": cell.terrain,
                "env_kwargs": plain(cell.env_kwargs, cell.name), **aggregate(rows[c, cell.name])}
               for c in controllers for cell in cells]
    report = {"spec": spec, "results": results}
    write_reports(out_dir, report)
    return report


def _run_chunks(cells, controllers, folders, episodes, seed, out_dir, workers, chunk, progress,
                allow_robot_mismatch=False, address=None) -> dict:
    """Rows of every pair by (controller, cell name), running the chunks not on disk yet."""
    chunks = [_Chunk(c, cell, s, min(chunk, seed + episodes - s),
                     out_dir / "chunks" / folders[c] / cell.name / f"{s}.json", allow_robot_mismatch)
              # seeds outermost: an interrupted matrix has its first seeds in every cell, not whole cells
              for s in range(seed, seed + episodes, chunk) for c in controllers for cell in cells]
    done = [_finished(ch) for ch in chunks]
    todo = [i for i, rows in enumerate(done) if rows is None]
    total = len(controllers) * len(cells) * episodes
    initial = sum(ch.episodes for ch, rows in zip(chunks, done, strict=True) if rows is not None)
    if address is None and (workers == 1 or len(todo) <= 1):
        with tqdm(total=total, initial=initial, unit="ep", desc="robustness", disable=not progress) as bar:
            for i in todo:
                done[i] = _run_chunk(chunks[i])
                bar.update(chunks[i].episodes)
    elif todo:
        outcomes = run_tasks(
            _run_chunk_in_worker, [chunks[i] for i in todo], desc="robustness", unit="ep", address=address,
            names=[f"chunk {chunks[i].path.relative_to(out_dir)}" for i in todo], local_cpus=workers,
            max_in_flight=workers, sizes=[chunks[i].episodes for i in todo], initial=initial, total=total,
            on_failure="; the other chunks go on, and a rerun resumes", progress=progress)
        failed = [o for o in outcomes if isinstance(o, TaskFailure)]
        if failed:
            raise failed[0].error
        for i, chunk_rows in zip(todo, outcomes, strict=True):
            done[i] = chunk_rows
    rows: dict[tuple[str, str], list[dict]] = {}
    for ch, chunk_rows in zip(chunks, done, strict=True):
        rows.setdefault((ch.controller, ch.cell.name), []).extend(chunk_rows)
    return rows
