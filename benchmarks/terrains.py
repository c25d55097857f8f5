"""The tables of docs/terrains.md and docs/terrain-tables.md: controllers on every terrain kind (presets and
held-out draws).

Run: .venv/bin/python benchmarks/terrains.py NAME=POLICY ... [--episodes 100] [--out docs/terrains.json]
     [--terrains standard,heldout,...]
POLICY is what `flipper-rl eval --policy` takes. Each (controller, terrain) cell is one
`flipper-rl eval`-equivalent run of seeded episodes (seeds 0..episodes-1) on the env that
terrain runs on (flights up: FlipperStairs-v0, 150 steps; the rest: FlipperTerrain-v0, 400).
With --out, cells already there (same policy and episode count) are skipped, so an interrupted
run resumes, and the Markdown tables are printed from everything in the file.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import evaluate
from flipper_rl.sim.terrain.catalogue import TERRAINS, env_id_for

DEFAULT_TERRAINS = ("standard", "heldout", "stairs-down", "stairs-down-heldout", "curb-up", "curb-down",
                    "curb-heldout", "ramp-up", "ramp-down", "ramp-heldout", "mixed", "mixed-heldout")


def _cell(s: dict) -> str:
    t = s["mean_time_to_goal_s"]
    return (f"{s['success_rate']:.2f} | {s['flip_rate']:.2f} | {'-' if t is None else f'{t:.1f}'} | "
            f"{s['mean_sq_gyro']:.4f} | {s['episodes']}")


def tables(results: dict) -> str:
    """One Markdown table per kind: rows = controllers, one block of columns per terrain."""
    out = []
    by_kind: dict[str, list[str]] = {}
    for terrain in DEFAULT_TERRAINS + tuple(t for r in results.values() for t in r["cells"]):
        kind = TERRAINS[terrain].kind
        if terrain not in by_kind.setdefault(kind, []):
            by_kind[kind].append(terrain)
    for kind, names in by_kind.items():
        names = [t for t in names if any(t in r["cells"] for r in results.values())]
        if not names:
            continue
        out.append(f"\n### {kind}\n")
        out.append("| controller | terrain | success | flips | time to goal (s) | sq gyro | episodes |")
        out.append("|---|---|---|---|---|---|---|")
        for name, r in results.items():
            for t in names:
                if t in r["cells"]:
                    out.append(f"| {name} | {t} | {_cell(r['cells'][t])} |")
    return "\n".join(out)


def overview(results: dict) -> str:
    """One table: a row per terrain, a column per controller (success / flip rate / sq gyro)."""
    names = list(results)
    terrains = [t for t in DEFAULT_TERRAINS if any(t in r["cells"] for r in results.values())]
    out = ["| terrain | kind | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for t in terrains:
        cells = []
        for name in names:
            s = results[name]["cells"].get(t)
            cells.append("-" if s is None else
                         f"{s['success_rate']:.2f} / {s['flip_rate']:.2f} / {s['mean_sq_gyro']:.4f} ({s['episodes']})")
        out.append(f"| {t} | {TERRAINS[t].kind} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policies", nargs="*", help="NAME=POLICY pairs (none: print the tables of --out)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--terrains", default=",".join(DEFAULT_TERRAINS))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    terrains = args.terrains.split(",")
    unknown = [t for t in terrains if t not in TERRAINS]
    if unknown:
        parser.error(f"unknown terrain(s) {', '.join(unknown)}; allowed: {', '.join(TERRAINS)}")
    results = json.loads(args.out.read_text()) if args.out and args.out.exists() else {}
    for pair in args.policies:
        name, _, policy = pair.partition("=")
        policy = policy or name
        entry = results.setdefault(name, {"policy": policy, "cells": {}})
        for terrain in terrains:
            done = entry["cells"].get(terrain)
            if done and done["episodes"] == args.episodes and entry["policy"] == policy:
                continue
            env_id = env_id_for(terrain)
            factory, needs = controller_factory(policy, env_id)
            start = time.perf_counter()
            summary, _ = evaluate(factory, args.episodes, 0, {"terrain": terrain, **needs}, progress=True,
                                  env_id=env_id)
            summary["env"], summary["wall_s"] = env_id, round(time.perf_counter() - start, 1)
            entry["policy"], entry["cells"][terrain] = policy, summary
            print(f"{name} on {terrain}: {_cell(summary)}", flush=True)
            if args.out:  # merge into the file as it is now: another run of this script may share it
                current = json.loads(args.out.read_text()) if args.out.exists() else {}
                merged = current.setdefault(name, {"policy": policy, "cells": {}})
                merged["policy"], merged["cells"][terrain] = policy, summary
                args.out.write_text(json.dumps(current, indent=2) + "\n")
                results = current
    print("success / flip rate / sq gyro (episodes)\n")
    print(overview(results))
    print(tables(results))


if __name__ == "__main__":
    main()
