"""Write each shipped controller's ride (ISO 2631-1 at the seat) into its model card, from the committed
comfort matrices (docs/comfort.md).

Run: .venv/bin/python benchmarks/comfort_cards.py [--check]

No episode is re-run: a card's ``comfort`` block copies the cells of the first matrix in ``MATRICES``
that holds the controller (by its name or an alias), with the command that made the matrix. ``--check``
writes nothing and fails if a card's block differs from what the matrices give.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flipper_rl.sim.comfort import band

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
CARDS = ROOT / "src" / "flipper_rl" / "control" / "pretrained"
MATRICES = (  # (matrix under docs/, the command that wrote it): searched in this order
    ("comfort/comfort-b-free-100",
     "flipper-rl robustness --matrix comfort-b-free --controllers flat,paper-posture,random,scripted,"
     "pretrained-dagger,pretrained,pretrained-multi,pretrained-rl --episodes 100 "
     "--out runs/robustness/comfort-b-free-100"),
    ("comfort/comfort-chair-100",
     "flipper-rl robustness --matrix comfort-chair --controllers scripted,pretrained-passenger --episodes 100 "
     "--out runs/robustness/comfort-chair-100"),
    ("robustness/carry-pretrained-carry-200",  # the passenger chair: every lever, 1.25 ms, 200 a cell
     "flipper-rl robustness --matrix carry --controllers pretrained-carry --episodes 200 --seed 100000 --workers 1 "
     "--out runs/robustness/carry-carry-200"),
)
FIELDS = {  # card key -> robustness record key
    "mean_comfort_av_mps2": "mean_comfort_av_mps2", "mean_comfort_vdv_z_mps175": "mean_comfort_vdv_z_mps175",
    "max_comfort_crest_factor": "max_comfort_crest_factor", "mean_peak_jerk_mps3": "mean_peak_jerk_mps3",
    "max_seat_pitch_deg": "max_seat_pitch_deg", "max_seat_pitch_rate_deg_s": "max_seat_pitch_rate_deg_s",
    "success_rate": "success_rate", "flips": "flips",
}


def comfort_block(names: list[str]) -> dict | None:
    """The ``comfort`` block of the controller known by ``names``: None if no matrix holds it."""
    for folder, command in MATRICES:
        report = json.loads((DOCS / folder / "matrix.json").read_text())
        results = [r for r in report["results"] if r["controller"] in names]
        if not results:
            continue
        cells = {}
        for r in results:
            cell = {key: (round(r[src], 4) if isinstance(r[src], float) else r[src]) for key, src in FIELDS.items()}
            cell["band"] = band(r["mean_comfort_av_mps2"])
            cells[r["cell"]] = {"label": r["label"], "robot": r["env_kwargs"]["robot"],
                                "physics_dt_s": r["env_kwargs"]["physics_dt_s"], **cell}
        return {"standard": "ISO 2631-1:1997 at the seat surface under the passenger (docs/comfort.md)",
                "episodes_per_cell": report["spec"]["episodes"], "seed": report["spec"]["seed"],
                "command": command, "matrix": f"docs/{folder}/matrix.json", "cells": cells}
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true", help="Write nothing; fail on a stale card.")
    args = parser.parse_args()
    stale = []
    for path in sorted(CARDS.glob("*.json")):
        card = json.loads(path.read_text())
        block = comfort_block([card["name"], *card.get("aliases", [])])
        if block is None:
            raise SystemExit(f"{path.name}: no comfort matrix holds {card['name']}; add it to one of {MATRICES}")
        if card.get("comfort") != block:
            stale.append(path.name)
            if not args.check:
                card["comfort"] = block
                path.write_text(json.dumps(card, indent=2) + "\n")  # the cards' own format
        rides = [f"{cell} a_v {v['mean_comfort_av_mps2']:.2f}" for cell, v in block["cells"].items()]
        print(f"{path.name}: {', '.join(rides)}")
    if args.check and stale:
        raise SystemExit(f"stale comfort blocks: {', '.join(stale)}")


if __name__ == "__main__":
    main()
