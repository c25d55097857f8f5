"""The learned controller shipped in the package climbs, seeing only what a real robot sees."""

import pytest

from flipper_rl.agents.policies.load import load_controller, pretrained_path
from flipper_rl.control.evaluation import evaluate


def test_pretrained_policy_is_small_and_climbs_standard():
    assert pretrained_path().stat().st_size < 8_000_000
    controller = load_controller("pretrained")
    assert controller.env_kwargs == {"proprioception": True}
    keys = {k.name for k in controller.policy.spec.keys}
    assert keys == {"front_depth", "back_depth", "imu", "proprio"}, "no privileged state at run time"
    summary, _ = evaluate(lambda s: controller, episodes=3, seed=0, env_kwargs=controller.env_kwargs,
                          progress=False)
    assert summary["success_rate"] == 1.0 and summary["flip_rate"] == 0.0


def test_every_shipped_policy_has_a_model_card_and_loads():
    from flipper_rl.agents.policies.load import shipped_policies

    cards = shipped_policies()
    assert {"pretrained", "pretrained-dagger"} <= set(cards)
    for name, card in cards.items():
        for key in ("algorithm", "training_command", "reward", "env_steps", "wall_clock_s", "machine", "eval"):
            assert key in card, f"{name}: model card lacks {key}"
        assert load_controller(name).policy.spec.keys


def test_every_model_card_gives_the_ride_its_comfort_matrix_measured():
    import json
    from pathlib import Path

    from flipper_rl.agents.policies.load import shipped_policies
    from flipper_rl.sim.comfort import band

    root = Path(__file__).resolve().parent.parent
    for name, card in shipped_policies().items():
        comfort = card["comfort"]
        records = {(r["controller"], r["cell"]): r
                   for r in json.loads((root / comfort["matrix"]).read_text())["results"]}
        assert comfort["cells"] and comfort["episodes_per_cell"] >= 100, name
        names = {card["name"], *card.get("aliases", [])}
        for cell, entry in comfort["cells"].items():
            record = next(r for (c, k), r in records.items() if k == cell and c in names)
            av = record["mean_comfort_av_mps2"]
            assert entry["mean_comfort_av_mps2"] == pytest.approx(av, abs=1e-4), (name, cell)
            assert entry["band"] == band(entry["mean_comfort_av_mps2"]) and entry["physics_dt_s"] <= 0.00125
            assert entry["flips"] == record["flips"] and entry["robot"].endswith("-cushion")
