"""numpy's arithmetic on one float, without its per-call cost: what the env step asks of single numbers.

``np.clip`` on a scalar goes through several Python wrappers (a few us a call); the env step clips a
handful of single numbers every control step. These give the same floats, so no figure moves.
"""

from __future__ import annotations


def clip(x: float, lo: float, hi: float) -> float:
    """``np.clip(x, lo, hi)`` of one number (``lo <= hi``), the same float: a bound only where x is beyond
    it, so x itself on a tie (which decides the sign of a zero: ``np.clip(-0.0, 0.0, 1.0)`` is -0.0) and
    where it is NaN (``tests/test_step_fast.py``)."""
    return lo if x < lo else (hi if x > hi else x)
