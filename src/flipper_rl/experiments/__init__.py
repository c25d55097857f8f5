"""Many runs or many episodes, and reading them back: sweeps, robustness matrices, reports and plots.

Above :mod:`flipper_rl.training` (one run) and :mod:`flipper_rl.integrations.sb3` (one baseline run).
"""
