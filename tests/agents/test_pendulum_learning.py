"""Learning check: our DDPG with MLP encoders solves Pendulum-v1 on a CPU budget."""

from __future__ import annotations

import pytest

from flipper_rl.agents.policies.actor import PolicyController, load_policy
from flipper_rl.control.evaluation import evaluate
from flipper_rl.training.config import make_config
from flipper_rl.training.run import train


@pytest.mark.slow
def test_ddpg_learns_pendulum(tmp_path):
    # fast preset as shipped; seeds 0-3 all reached about -150 by 5000 steps (-127..-131
    # on fresh seeds from the best checkpoint), 8000 steps leave a margin (~35 s, 1 thread)
    cfg = make_config("fast", overrides=dict(env_id="Pendulum-v1", total_steps=8000,
                                             eval_every=1000, eval_episodes=5, seed=0,
                                             torch_threads=1))
    train(cfg, tmp_path, progress=False)
    controller = PolicyController(load_policy(tmp_path))
    result, _ = evaluate(lambda s: controller, 10, 12345, progress=False, env_id="Pendulum-v1")
    assert result["mean_return"] > -250, result
