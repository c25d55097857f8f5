"""One training run for :mod:`flipper_rl.agents`: configs and presets, checkpoints, logs, its directory."""
