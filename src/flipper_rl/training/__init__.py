"""Training loop, checkpoints, logs, plots and benchmarks for :mod:`flipper_rl.agents`."""
