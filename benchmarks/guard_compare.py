"""A robustness matrix with and without the tip-over guard (or the edge governor), episode by episode on the
same seeds.

Give the matrix's run folder of the controller alone and that of the same controller behind the guard
(``NAME+guard``, :mod:`flipper_rl.control.guarded`; ``--suffix +edge``: behind the edge governor,
:mod:`flipper_rl.control.edge_governed`), run with the same matrix, seed and episodes. Per
cell it counts the flips and successes of both (Wilson 95 % intervals), the stops, the episodes the guard
took over, its **false alarms** (it took over where the controller alone did not tip over), the flips it
prevented and any it caused, the successes it cost, and the control steps to the goal of the episodes both
reached (their means, without and with); or, with ``--other-controller``, any two controllers' runs of the same
episodes (a policy as torch and through the runtime on native images). Writes ``--out`` (JSON, with the seeds of every
such episode) and prints a Markdown table::

    .venv/bin/python benchmarks/guard_compare.py --plain runs/robustness/carry-full-carry-200 \\
        --plain-controller pretrained-carry --guarded runs/robustness/carry-full-carry-guard-200 \\
        --out docs/guard/carry-full-pretrained-carry-guard-200.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flipper_rl.control.guarded import GUARD_SUFFIX
from flipper_rl.experiments.robustness_report import chunk_rows, is_stop, wilson_interval


def rows_by_cell(run_dir: Path, controller: str) -> dict[str, dict[int, dict]]:
    """{cell name: {seed: episode row}} of one controller's chunks in a matrix run folder."""
    cells = {cell: {row["seed"]: row for row in rows}
             for (name, cell), rows in chunk_rows(run_dir).items() if name == controller}
    if not cells:
        raise SystemExit(f"{run_dir} has no chunks of {controller!r}: is it a controller of that matrix?")
    return cells


def compare(plain: dict[int, dict], guarded: dict[int, dict]) -> dict:
    seeds = sorted(set(plain) & set(guarded))
    took = [s for s in seeds if (guarded[s].get("guard_steps") or 0) > 0]
    n = len(seeds)
    out = {"episodes": n}
    for prefix, rows in (("", plain), ("guard_", guarded)):
        flips, succ = sum(rows[s]["flipped"] for s in seeds), sum(rows[s]["success"] for s in seeds)
        out |= {f"{prefix}flips": flips, f"{prefix}flip_ci95": list(wilson_interval(flips, n)),
                f"{prefix}successes": succ, f"{prefix}success_ci95": list(wilson_interval(succ, n)),
                f"{prefix}stops": sum(is_stop(rows[s]) for s in seeds)}
    alarms = [s for s in took if not plain[s]["flipped"]]
    out |= {"took_over": len(took), "false_alarms": len(alarms),
            "false_alarm_ci95": list(wilson_interval(len(alarms), n)),
            "false_alarm_seeds": alarms,
            "prevented_seeds": [s for s in seeds if plain[s]["flipped"] and not guarded[s]["flipped"]],
            "caused_seeds": [s for s in seeds if guarded[s]["flipped"] and not plain[s]["flipped"]],
            "kept_flip_seeds": [s for s in seeds if guarded[s]["flipped"] and plain[s]["flipped"]],
            "successes_lost_seeds": [s for s in seeds if plain[s]["success"] and not guarded[s]["success"]]}
    both = [s for s in seeds if plain[s]["success"] and guarded[s]["success"]]
    out |= {"both_reached": len(both), "mean_steps_both": sum(plain[s]["steps"] for s in both) / max(len(both), 1),
            "guard_mean_steps_both": sum(guarded[s]["steps"] for s in both) / max(len(both), 1)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plain", type=Path, required=True, help="The matrix run folder without the guard.")
    parser.add_argument("--plain-controller", required=True, help="The controller's name in that matrix.")
    parser.add_argument("--guarded", type=Path, required=True, help="The run folder with NAME+guard.")
    parser.add_argument("--suffix", default=GUARD_SUFFIX, help="The wrapper's suffix (+guard, +edge).")
    parser.add_argument("--other-controller", default=None,
                        help="The second run's controller by its whole name instead of NAME + suffix: the same "
                             "policy another way, e.g. exported/pretrained-carry+native through the runtime.")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    plain = rows_by_cell(args.plain, args.plain_controller)
    other = args.other_controller or args.plain_controller + args.suffix
    guarded = rows_by_cell(args.guarded, other)
    cells = {c: compare(plain[c], guarded[c]) for c in guarded if c in plain}
    if not cells:
        raise SystemExit(f"no cell of {args.guarded} is in {args.plain}")
    total = {k: sum(r[k] for r in cells.values()) for k in ("episodes", "flips", "guard_flips", "successes",
                                                           "guard_successes", "took_over", "false_alarms",
                                                           "both_reached")}
    for key in ("mean_steps_both", "guard_mean_steps_both"):
        total[key] = sum(r[key] * r["both_reached"] for r in cells.values()) / max(total["both_reached"], 1)
    total["flip_ci95"] = list(wilson_interval(total["flips"], total["episodes"]))
    total["guard_flip_ci95"] = list(wilson_interval(total["guard_flips"], total["episodes"]))
    total["false_alarm_ci95"] = list(wilson_interval(total["false_alarms"], total["episodes"]))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"plain": str(args.plain), "guarded": str(args.guarded),
                                    "controller": args.plain_controller, "other": other, "total": total,
                                    "cells": cells},
                                   indent=1) + "\n")
    pct = lambda ci: f"{100 * ci[0]:.2f}-{100 * ci[1]:.2f} %"  # noqa: E731
    print(f"| cell | episodes | flips without [95 %] | flips, {other} [95 %] | successes without / with "
          "| stopped with | took over | false alarms [95 %] | steps to the goal, both reached: without / with |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, r in [*cells.items(), ("all", total)]:
        stops = r.get("guard_stops", "")
        print(f"| {name} | {r['episodes']} | {r['flips']} [{pct(r['flip_ci95'])}] | {r['guard_flips']} "
              f"[{pct(r['guard_flip_ci95'])}] | {r['successes']} / {r['guard_successes']} | {stops} | "
              f"{r['took_over']} | {r['false_alarms']} [{pct(r['false_alarm_ci95'])}] | "
              f"{r['mean_steps_both']:.1f} / {r['guard_mean_steps_both']:.1f} |")


if __name__ == "__main__":
    main()
