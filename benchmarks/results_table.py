"""A results table, every controller on `standard` and on the held-out flights (the first one: docs/results-history.md).

Run: .venv/bin/python benchmarks/results_table.py NAME=POLICY ... [--episodes 100] [--out docs/results.json]
POLICY is what `flipper-rl eval --policy` takes (a reference name, 'pretrained', a run dir or a
checkpoint). Prints a Markdown table; with --out also writes every summary as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flipper_rl.agents.policies.load import controller_factory
from flipper_rl.control.evaluation import evaluate

TERRAINS = ("standard", "heldout")


def _cell(summary: dict) -> str:
    t = summary["mean_time_to_goal_s"]
    return (f"{summary['success_rate']:.2f} | {summary['flip_rate']:.2f} | "
            f"{'-' if t is None else f'{t:.1f}'} | {summary['mean_sq_gyro']:.4f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("policies", nargs="+", help="NAME=POLICY pairs")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    results = json.loads(args.out.read_text()) if args.out and args.out.exists() else {}
    header = " | ".join(f"{t}: success | flips | time to goal (s) | sq gyro" for t in TERRAINS)
    print(f"| controller | {header} |")
    print("|---|" + "---|" * 4 * len(TERRAINS))
    for pair in args.policies:
        name, _, policy = pair.partition("=")
        factory, needs = controller_factory(policy or name)
        row = {}
        for terrain in TERRAINS:
            summary, _ = evaluate(factory, args.episodes, args.seed, {"terrain": terrain, **needs},
                                  progress=False)
            row[terrain] = summary
        results[name] = {"policy": policy or name, **row}
        print(f"| {name} | " + " | ".join(_cell(row[t]) for t in TERRAINS) + " |", flush=True)
        if args.out:
            args.out.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
