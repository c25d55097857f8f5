"""What a refactor must not change: every preset's run config and every shipped controller's figures.

Writes one JSON file: each preset's ``make_config(preset).to_json()`` and the ``eval --json`` summary of
every shipped controller (and the scripted reference) on ``standard`` and ``heldout``, on its own robot.
Run it before and after a change and compare the two files byte for byte::

    .venv/bin/python benchmarks/refactor_invariants.py --out /tmp/before.json
    # ... the change ...
    .venv/bin/python benchmarks/refactor_invariants.py --out /tmp/after.json
    cmp /tmp/before.json /tmp/after.json

``--episodes`` (default 20, what ``eval`` runs by default) sets the episodes per summary. Where a later
change adds summary keys or presets on purpose, ``--compare BEFORE AFTER --ignore-key K`` compares two
such files with exactly those keys (and the presets only one of them has) left out, and says what differs::

    .venv/bin/python benchmarks/refactor_invariants.py --compare /tmp/before.json /tmp/after.json \
        --ignore-key physics_failure_rate --ignore-key max_tilt_deg
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
CLI = str(ROOT / ".venv" / "bin" / "flipper-rl")
TERRAINS = ("standard", "heldout")


def preset_configs() -> dict[str, object]:
    """Every preset's config as ``config.json`` would hold it."""
    from flipper_rl.training.config import make_config
    from flipper_rl.training.presets import PRESETS

    return {name: make_config(name).to_json() for name in sorted(PRESETS)}


def controllers() -> list[tuple[str, str | None]]:
    """(controller, robot) of every shipped controller by its card's own name, and the scripted one."""
    from flipper_rl.control.shipped import shipped_policies

    cards = {card["name"]: card for card in shipped_policies().values()}
    return [("scripted", None)] + [(name, cards[name].get("robot")) for name in sorted(cards)]


def eval_summary(policy: str, robot: str | None, terrain: str, episodes: int) -> dict:
    """The last line of ``flipper-rl eval --json``, parsed."""
    cmd = [CLI, "eval", "--policy", policy, "--terrain", terrain, "--episodes", str(episodes), "--json"]
    if robot is not None:
        cmd += ["--robot", robot]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def compare(before: Path, after: Path, ignore: list[str]) -> bool:
    """Print what differs between two records but the ``ignore`` keys and presets new in ``after``."""
    b, a = (json.loads(p.read_text()) for p in (before, after))
    same = True
    for name in sorted(b["presets"]):
        if a["presets"].get(name) != b["presets"][name]:
            same = False
            print(f"preset {name}: differs" if name in a["presets"] else f"preset {name}: gone")
    print(f"presets new in {after}: {sorted(set(a['presets']) - set(b['presets'])) or 'none'}")
    for key in sorted(b["eval"]):
        theirs = {k: v for k, v in a["eval"].get(key, {}).items() if k not in ignore}
        ours = {k: v for k, v in b["eval"][key].items() if k not in ignore}
        if theirs != ours:
            same = False
            changed = sorted(k for k in set(ours) | set(theirs) if ours.get(k) != theirs.get(k))
            print(f"eval {key}: " + ", ".join(f"{k} {ours.get(k)!r} -> {theirs.get(k)!r}" for k in changed))
    print(f"{len(b['presets'])} presets and {len(b['eval'])} summaries: " + ("identical" if same else "DIFFERENT")
          + (f" but for {', '.join(ignore)}" if ignore else ""))
    return same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path)
    parser.add_argument("--compare", type=Path, nargs=2, metavar=("BEFORE", "AFTER"))
    parser.add_argument("--ignore-key", action="append", default=[])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--configs-only", action="store_true", help="Skip the evaluations.")
    args = parser.parse_args()
    if args.compare:
        sys.exit(0 if compare(*args.compare, args.ignore_key) else 1)
    if args.out is None:
        parser.error("--out is required (or --compare BEFORE AFTER)")
    record: dict[str, object] = {"presets": preset_configs(), "eval": {}}
    if not args.configs_only:
        jobs = [(p, r, t) for p, r in controllers() for t in TERRAINS]
        for policy, robot, terrain in tqdm(jobs, desc="eval", unit="summary", file=sys.stderr):
            record["eval"][f"{policy}/{terrain}"] = eval_summary(policy, robot, terrain, args.episodes)
    args.out.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
