"""DrQ random shift: a crop of the edge-padded stack, one offset per stack, vectors untouched."""

from __future__ import annotations

import numpy as np
import torch

from flipper_rl.agents.augment import augment_batch, random_shift
from flipper_rl.agents.batch import Batch
from flipper_rl.agents.obs import ObsSpec


def test_random_shift_is_a_crop_of_the_padded_stack_with_one_offset_per_stack():
    gen = torch.Generator().manual_seed(0)
    depth = torch.rand(16, 4, 10, 12)
    out = random_shift(depth, 2, gen)
    padded = torch.nn.functional.pad(depth, (2, 2, 2, 2), mode="replicate")
    offsets = set()
    for b in range(16):
        found = [(dy, dx) for dy in range(5) for dx in range(5)
                 if torch.equal(out[b], padded[b, :, dy:dy + 10, dx:dx + 12])]
        assert len(found) == 1, "every frame of a stack shifts by the same offset"
        offsets.add(found[0])
    assert len(offsets) > 4  # the offsets really vary across samples
    assert torch.equal(random_shift(depth, 0, gen), depth)
    again = random_shift(depth, 2, torch.Generator().manual_seed(0))
    assert torch.equal(again, out)  # seeded: reproducible


def test_augment_batch_shifts_stacks_only(stacking_env_cls):
    spec = ObsSpec.from_space(stacking_env_cls().observation_space)
    obs = {"front_depth": torch.rand(8, 4, 34, 34), "back_depth": torch.rand(8, 4, 34, 34), "imu": torch.rand(8, 6)}
    batch = Batch(obs, torch.zeros(8, 2), torch.zeros(8, 1), {k: v.clone() for k, v in obs.items()},
                  torch.zeros(8, 1))
    out = augment_batch(batch, spec, 3, torch.Generator().manual_seed(1))
    assert torch.equal(out.obs["imu"], obs["imu"]) and out.actions is batch.actions
    assert not torch.equal(out.obs["front_depth"], obs["front_depth"])
    assert not torch.equal(out.obs["front_depth"], out.next_obs["front_depth"])  # independent draws
    assert np.isclose(out.obs["back_depth"].mean(), obs["back_depth"].mean(), atol=0.05)


def test_sac_trains_with_augmentation(tmp_path):
    from flipper_rl.training.config import make_config
    from flipper_rl.training.run import train

    cfg = make_config(algo="sac", overrides={
        "env_id": "FlipperSynthetic-v0", "env_kwargs": {"episode_len": 20}, "total_steps": 60, "learning_starts": 20,
        "batch_size": 8, "buffer_size": 100, "conv_filters": (4,), "hidden": (16,), "vector_dim": 8,
        "augment_shift_px": 2, "eval_episodes": 1, "eval_every": 60, "log_every": 20})
    assert train(cfg, tmp_path, progress=False)["updates"] > 0
