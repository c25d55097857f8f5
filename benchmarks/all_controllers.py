"""One table of every controller (docs/results.md), assembled from the committed evaluation records.

Run: .venv/bin/python benchmarks/all_controllers.py [--out docs/all_controllers.md]

No episode is re-run: every figure comes from a record that an evaluation command wrote (each
source says which): the reference and DAgger rows from `benchmarks/results_table.py`'s JSON files
(`docs/results*.json`), the shipped controllers from their model cards
(`src/flipper_rl/control/pretrained/*.json`, `flipper-rl eval --json`), the fine-tuning tries scored on both
terrains from their `flipper-rl eval --json` records (`docs/runs/finetune_tries/`), and the benchmark settings from the
sweep's `final_eval.json` files (`docs/runs/future_work/`, mean over the seeds done). All are 100
seeded episodes (seeds 0-99) per terrain.

The comfort columns (ISO 2631-1 at the seat, docs/comfort.md) come from the committed robustness
matrices named in ``COMFORT``: every controller whose weights are kept, on its own robot with a seat
cushion at the 1.25 ms physics step where the seat's figures converge. Rows whose weights were not kept
(the tries and the benchmark runs keep their records only) have none.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from flipper_rl.experiments.report import collect

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
CARDS = ROOT / "src" / "flipper_rl" / "control" / "pretrained"
TERRAINS = ("standard", "heldout")
REFERENCE_ROWS = (  # (file, key, label, how it was made)
    ("results.json", "flat", "flat", "reference (flippers level)"),
    ("results.json", "paper-posture", "paper-posture", "reference (front +90, rear -90)"),
    ("results.json", "random", "random", "reference (random actions)"),
    ("results.json", "scripted", "scripted", "reference (reads the true pose and the flight)"),
    ("results_c.json", "paper DDPG 2D (final)", "paper DDPG 2D, 15k steps", "RL, the paper's DDPG"),
    ("results_d.json", "paper DDPG 3D (final)", "paper DDPG 3D, 15k steps", "RL, the paper's DDPG"),
    ("results.json", "bc-only", "behaviour cloning only", "imitation of the scripted controller"),
)

FINETUNE_ROWS = (  # (run, snapshot step, how it was made): fine-tuning tries scored on both terrains
    ("finetune_g100_s0", 15066, "TD3+BC fine-tuning of pretrained-dagger, gyro weight 100"),
    ("finetune_g300_s0", 12604, "TD3+BC fine-tuning of pretrained-dagger, gyro weight 300"),
    ("finetune_g300_s1", 10051, "TD3+BC fine-tuning of pretrained-dagger, gyro weight 300, seed 1"),
    ("finetune_g1000_s0", 10019, "TD3+BC fine-tuning of pretrained-dagger, gyro weight 1000"),
    ("finetune_g300_hard_s0", 10102,
     "TD3+BC fine-tuning of pretrained-dagger, gyro weight 300, half the flights from the hardest quarter"),
    ("finetune_g300_hard_s1", 12555,
     "TD3+BC fine-tuning of pretrained-dagger, gyro weight 300, half the flights from the hardest quarter, seed 1"),
)


COMFORT = (  # (matrix under docs/, cell, the table's terrain); the first record of a controller wins
    ("comfort/comfort-b-free-100", "standard_cushion", "standard"),
    ("comfort/comfort-b-free-100", "heldout_cushion", "heldout"),
    # the passenger controller runs on its own robot only: tracked-chair-cushion, 80 kg, flights up
    ("comfort/comfort-chair-100", "heldout_80kg_cushion", "heldout"),
)
COMFORT_COLUMNS = ("standard a_v (m/s^2)", "heldout a_v (m/s^2)", "heldout VDV z (m/s^1.75)",
                   "heldout peak jerk (m/s^3)", "heldout largest seat pitch (deg)")


def comfort_records() -> dict[tuple[str, str], dict]:
    """(controller as the matrix names it, terrain) -> its robustness record, over ``COMFORT``."""
    out: dict[tuple[str, str], dict] = {}
    reports = {folder: json.loads((DOCS / folder / "matrix.json").read_text()) for folder, _, _ in COMFORT}
    for folder, cell, terrain in COMFORT:
        for result in reports[folder]["results"]:
            if result["cell"] == cell:
                out.setdefault((result["controller"], terrain), result)
    return out


def _comfort_cells(names: list[str], records: dict[tuple[str, str], dict]) -> list[str]:
    """The comfort columns of the controller known by any of ``names`` ("-" where none was measured)."""
    def find(terrain: str) -> dict | None:
        return next((records[(n, terrain)] for n in names if (n, terrain) in records), None)

    def fmt(record: dict | None, key: str, spec: str) -> str:
        return spec.format(record[key]) if record and record.get(key) is not None else "-"
    standard, heldout = find("standard"), find("heldout")
    return [fmt(standard, "mean_comfort_av_mps2", "{:.2f}"), fmt(heldout, "mean_comfort_av_mps2", "{:.2f}"),
            fmt(heldout, "mean_comfort_vdv_z_mps175", "{:.1f}"), fmt(heldout, "mean_peak_jerk_mps3", "{:.0f}"),
            fmt(heldout, "max_seat_pitch_deg", "{:.0f}")]


def _cells(evals: list[dict]) -> list[str]:
    """success / flips / time / sq gyro of one terrain, as the mean over ``evals`` (seeds)."""
    def mean(key: str, fmt: str) -> str:
        values = [e[key] for e in evals if e.get(key) is not None]
        return fmt.format(float(np.mean(values))) if values else "-"
    return [mean("success_rate", "{:.2f}"), mean("flip_rate", "{:.2f}"), mean("mean_time_to_goal_s", "{:.1f}"),
            mean("mean_sq_gyro", "{:.4f}")]


def rows() -> list[tuple[str, str, str, list[dict], list[dict], list[str]]]:
    """(controller, how it was made, source, standard evals, held-out evals, the names its comfort records
    may have) of every row."""
    out = []
    for file, key, label, how in REFERENCE_ROWS:
        record = json.loads((DOCS / file).read_text())[key]
        out.append((label, how, f"docs/{file}", [record["standard"]], [record["heldout"]], [label]))
    for card_path in sorted(CARDS.glob("*.json")):
        card = json.loads(card_path.read_text())
        names = ", ".join([card["name"], *card.get("aliases", [])])
        ev = card["eval"]
        how = card["algorithm"].split(";")[0].split(":")[0]
        # a card evaluated on its own robot's matrix (pretrained-passenger: tracked-chair) has no b-free rows
        standard, heldout = ([ev[t]] if t in ev else [] for t in TERRAINS)
        out.append((f"`{names}` (shipped)", how, f"control/pretrained/{card_path.name}", standard, heldout,
                    [card["name"], *card.get("aliases", [])]))
    for run, step, how in FINETUNE_ROWS:
        base = DOCS / "runs" / "finetune_tries" / run
        evals = [json.loads((base / f"eval_{step}_{t}.json").read_text()) for t in TERRAINS]
        out.append((f"{run} step {step} (not shipped)", how, f"docs/runs/finetune_tries/{run}", [evals[0]], [evals[1]],
                    []))
    for name, runs in collect(DOCS / "runs" / "future_work").items():  # the benchmark report's grouping
        finals = [r["final"] for r in runs if r["final"]]
        if not finals:
            continue
        out.append((f"{name} (benchmark, {len(finals)} seed{'s' * (len(finals) > 1)})",
                    f"{finals[0]['algo']}, {finals[0]['steps']:,} env steps", "docs/runs/future_work",
                    [f["eval"]["standard"] for f in finals], [f["eval"]["heldout"] for f in finals], []))
    return out


def table() -> str:
    head = ["controller", "how it was made"] + [f"{t} {c}" for t in TERRAINS
                                                for c in ("success", "flips", "time (s)", "sq gyro")]
    head += [*COMFORT_COLUMNS, "source"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    records = comfort_records()
    for label, how, source, standard, heldout, names in rows():
        lines.append("| " + " | ".join([label, how, *_cells(standard), *_cells(heldout),
                                        *_comfort_cells(names, records), source]) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    text = table()
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
