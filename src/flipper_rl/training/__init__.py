"""The run skeleton for :mod:`flipper_rl.agents`: configs and presets, checkpoints, logs, sweeps, plots."""
