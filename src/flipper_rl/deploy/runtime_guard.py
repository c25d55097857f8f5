"""The tip-over guard inside the on-robot runtime (``RuntimeConfig(guard=GuardConfig(...))``).

After the network's command of an ``ok`` step, :class:`~flipper_rl.deploy.guard.TipGuard` reads the IMU the
runtime took for that step (its mean over the control period, ``imu_mode="period_mean"``, what the guard
is measured on) and may replace the flipper pairs' command and scale the belts: ``Command.belt_scale``
(0 stopped, below 0 backwards, a fraction of the belts' speed) with ``drive`` False where it stops them.
Where the command has a belt speed and the guard scales it, that speed is set to the contract's fastest
(the lever at full, as in the simulation, :class:`flipper_rl.control.belts.BeltDriver`), so that the
belt driver runs ``belt_scale`` times it. Hold and safe steps are the runtime's own (the guard is not
stepped on them). The previous action fed back to the policy is the guarded one, as the simulated chair
feeds back what it was sent.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flipper_rl.deploy.contract import Contract, ContractError
from flipper_rl.deploy.guard import GuardConfig, TipGuard


def make_guard(contract: Contract, config: GuardConfig | None, limits: tuple[np.ndarray, np.ndarray],
               n_flippers: int) -> TipGuard | None:
    """The guard of a runtime (None without ``config``).

    Raises:
        ContractError: The model has no IMU input or its robot not two flipper pairs (what the guard braces).
    """
    if config is None:
        return None
    if not contract.input("imu"):
        raise ContractError(f"{contract.model_path.parent}: the tip-over guard needs the IMU, and this model has "
                            "no imu input")
    if n_flippers != 2:
        raise ContractError(f"{contract.model_path.parent}: the tip-over guard braces two flipper pairs; this "
                            f"model commands {n_flippers} flipper servos")
    # it presses a pair to -limit: the smallest downward travel of the two (the contract's limits)
    limit_rad = float(min(-np.asarray(limits[0], dtype=np.float64)))
    if not limit_rad > 0:
        raise ContractError(f"flipper limits {limits} leave the guard no downward travel to brace with")
    return TipGuard(config, limit_rad, float(contract.raw["control_period_s"]))


def guarded(guard: TipGuard, command, imu: np.ndarray, action_of, fastest: np.ndarray):
    """``command`` (an ``ok`` :class:`~flipper_rl.deploy.runtime.Command`) as the guard leaves it; ``action_of``
    maps a physical command to its action (the contract's map, inverted), ``fastest`` is the command of
    the action at +1 everywhere (the belt speed's fastest)."""
    decision = guard.step(imu[:3], imu[3:], command.command[:2])
    if not decision.active and decision.belt_scale == 1.0:
        return command
    out = command.command.astype(np.float32)
    out[:2] = decision.flippers_rad
    speed = [i for i, name in enumerate(command.names) if name == "belt_speed"]
    if speed and decision.belt_scale != 1.0:
        out[speed[0]] = fastest[speed[0]]  # the guard's fraction of the fastest
    why = "tip-over guard: " + ("braced" if decision.active else "climb refused, belts stopped")
    return replace(command, command=out, action=action_of(out), drive=decision.belt_scale != 0,
                   belt_scale=decision.belt_scale, reason=why)
