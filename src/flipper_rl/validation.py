"""One validation path for every user-facing value: env keywords, terrain, configs.

Each check returns the value (converted where that is lossless, e.g. an int
given for a float) or raises :class:`ValueError` whose message names the
parameter, repeats the bad value and says what is allowed. Non-finite numbers
(NaN, +-inf) are refused everywhere: no parameter of this project means
anything at infinity, and an infinite update ratio or learning rate only
fails (or hangs) much later, far from its cause.

Dataclass configs declare their ranges once, on the field::

    lr: float = field(default=1e-3, metadata=bounds(gt=0, le=1))

and :func:`validate_fields` checks every field against its type hint and its
bounds; the same bounds drive the property-based tests.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

_BOUNDS = "flipper_rl.bounds"


def setting(default: Any, **limits: float) -> Any:
    """A dataclass field with its default and the :func:`bounds` ``limits`` that ``validate_fields`` checks."""
    return dataclasses.field(default=default, metadata=bounds(**limits))


def bounds(ge: float | None = None, gt: float | None = None, le: float | None = None,
           lt: float | None = None, min_len: int | None = None, max_len: int | None = None) -> dict:
    """Field metadata: inclusive (``ge``/``le``) or exclusive (``gt``/``lt``) numeric limits.

    For tuple fields the limits apply to every element, and ``min_len``/``max_len`` to the length.
    """
    return {_BOUNDS: {"ge": ge, "gt": gt, "le": le, "lt": lt, "min_len": min_len, "max_len": max_len}}


def field_bounds(f: dataclasses.Field) -> dict[str, Any]:
    """The :func:`bounds` of a dataclass field (all None when it declares none)."""
    return dict(f.metadata.get(_BOUNDS, bounds()[_BOUNDS]))


def describe_range(ge=None, gt=None, le=None, lt=None, **_) -> str:
    """Human-readable form of a range, e.g. ``'> 0 and <= 1'``."""
    parts = [f"{op} {v:g}" for op, v in ((">=", ge), (">", gt), ("<=", le), ("<", lt)) if v is not None]
    return " and ".join(parts) if parts else "any finite value"


def show(value: Any, max_chars: int = 100) -> str:
    """``repr(value)`` for an error message: on one line (a numpy array's repr spans several) and
    cut to ``max_chars``, so that the message stays one readable line whatever was passed."""
    text = repr(value)
    if "\n" in text:
        text = " ".join(text.split())
    return text if len(text) <= max_chars else text[: max_chars - 3] + "..."


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def check_number(name: str, value: Any, *, ge: float | None = None, gt: float | None = None,
                 le: float | None = None, lt: float | None = None, integer: bool = False) -> float | int:
    """A finite number within the given limits (``integer``: a whole number, returned as int).

    Raises:
        ValueError: Naming ``name``, the value and the allowed range.
    """
    kind = "a whole number" if integer else "a finite number"
    allowed = describe_range(ge, gt, le, lt)
    if not _is_number(value):
        raise ValueError(f"{name}={show(value)} is not {kind}; allowed: {allowed}")
    try:
        finite = math.isfinite(float(value))
    except OverflowError:  # a Python int past float range (10**400): as good as infinite
        finite = False
    if not finite:
        raise ValueError(f"{name}={show(value)} is not finite; allowed: {allowed}")
    given = value
    if integer:
        if float(value) != int(value):
            raise ValueError(f"{name}={show(value)} is not a whole number; allowed: {allowed}")
        value = int(value)
    else:
        value = float(value) + 0.0  # -0.0 becomes 0.0: numpy's uniform(-x, x) refuses x = -0.0
    if ((ge is not None and value < ge) or (gt is not None and value <= gt)
            or (le is not None and value > le) or (lt is not None and value >= lt)):
        raise ValueError(f"{name}={show(given)} is out of range; allowed: {allowed}")
    return value


def check_choice(name: str, value: Any, allowed: Sequence[Any]) -> Any:
    """``value`` if it is one of ``allowed``.

    Raises:
        ValueError: Naming ``name``, the value and the allowed choices.
    """
    # of the same kind *and* equal: True == 1, but True is not the choice 1. The kind is tested
    # first so that a value whose == is not a bool (a numpy array) is never compared.
    ok = any((type(value) is type(a) or (isinstance(value, str) and isinstance(a, str))) and value == a
             for a in allowed)
    if not ok:
        raise ValueError(f"{name}={show(value)}; allowed: {', '.join(repr(a) for a in allowed)}")
    return value


def check_bool(name: str, value: Any) -> bool:
    """A real bool (not 0/1, not a string).

    Raises:
        ValueError: Naming ``name`` and the value.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}={show(value)} is not a bool; allowed: True or False")
    return bool(value)


def check_instance(name: str, value: Any, cls: type | tuple[type, ...], *, optional: bool = False) -> Any:
    """``value`` if it is an instance of ``cls`` (or None, when ``optional``).

    Raises:
        ValueError: Naming ``name``, the value, its type and the allowed types.
    """
    if (optional and value is None) or isinstance(value, cls):
        return value
    names = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,)))
    raise ValueError(f"{name}={show(value)} is a {type(value).__name__}; allowed: {names}"
                     + (" or None" if optional else ""))


def check_vector(name: str, value: Any, length: int, **limits: float | None) -> tuple[float, ...]:
    """A sequence of ``length`` finite numbers, each within ``limits`` (as :func:`check_number`).

    Raises:
        ValueError: Naming ``name``, the value and what is allowed.
    """
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != length:
        raise ValueError(f"{name}={show(value)} must be {length} numbers, each {describe_range(**limits)}")
    return tuple(check_number(f"{name}[{i}]", v, **limits) for i, v in enumerate(value))


# --- dataclass configs ---------------------------------------------------------------
def optional_inner(tp: Any) -> Any:
    """``X`` for ``X | None`` (``Optional[X]``), else None."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0]
    return None


def describe_type(tp: Any) -> str:
    """What a value of type ``tp`` looks like, for error messages."""
    if typing.get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    inner = optional_inner(tp)
    if inner is not None:
        return describe_type(inner) + " or none"
    if typing.get_origin(tp) is tuple:
        elem = typing.get_args(tp)[0] if typing.get_args(tp) else int
        return f"comma-separated {'integers' if elem is int else 'numbers'}"
    if tp is dict or typing.get_origin(tp) is dict:
        return "a JSON object"
    return {bool: "true or false", int: "a whole number", float: "a finite number",
            str: "text"}.get(tp, getattr(tp, "__name__", str(tp)))


def check_typed(name: str, tp: Any, value: Any, limits: dict[str, Any] | None = None) -> Any:
    """Check ``value`` against type hint ``tp`` and numeric ``limits``; returns it normalised.

    Supports bool, int, float, str, Literal[...], tuple[int | float, ...] (given as a tuple, list or
    1-D numpy array), dict and ``X | None``.

    Raises:
        ValueError: Naming ``name``, the value and what is allowed.
    """
    limits = {k: v for k, v in (limits or {}).items() if v is not None}
    num = {k: v for k, v in limits.items() if k in ("ge", "gt", "le", "lt")}
    inner = optional_inner(tp)
    if inner is not None:
        return None if value is None else check_typed(name, inner, value, limits)
    if typing.get_origin(tp) is Literal:
        return check_choice(name, value, typing.get_args(tp))
    if tp is bool:
        return check_bool(name, value)
    if tp is int:
        if isinstance(value, (float, np.floating)) or not _is_number(value):
            raise ValueError(f"{name}={show(value)} is not a whole number; allowed: {describe_range(**num)}")
        return check_number(name, value, integer=True, **num)
    if tp is float:
        return check_number(name, value, **num)
    if typing.get_origin(tp) is tuple:
        elem = typing.get_args(tp)[0] if typing.get_args(tp) else int
        if isinstance(value, np.ndarray) and value.ndim == 1:
            value = list(value)  # e.g. np.ones(3) for a weight vector; elements are checked below
        lo, hi = limits.get("min_len"), limits.get("max_len")
        count = str(lo) if lo is not None and lo == hi else f"{lo or 0} to {hi if hi is not None else 'any'}"
        if not isinstance(value, (tuple, list)):
            raise ValueError(f"{name}={show(value)} is not {describe_type(tp)}; allowed: {count} "
                             f"{'whole numbers' if elem is int else 'numbers'}, each {describe_range(**num)}")
        if (lo is not None and len(value) < lo) or (hi is not None and len(value) > hi):
            raise ValueError(f"{name}={show(value)} has {len(value)} entries; allowed: {count}")
        return tuple(check_typed(f"{name}[{i}]", elem, v, num) for i, v in enumerate(value))
    if tp is dict or typing.get_origin(tp) is dict:
        if not isinstance(value, dict):
            raise ValueError(f"{name}={show(value)} is not a JSON object")
        return value
    if dataclasses.is_dataclass(tp):  # a nested config: validated by its own __post_init__
        if not isinstance(value, tp):
            raise ValueError(f"{name}={show(value)} is not a {tp.__name__}")
        return value
    if tp is str:
        if not isinstance(value, str) or not value:
            raise ValueError(f"{name}={show(value)} is not a non-empty text")
        return value
    raise TypeError(f"field {name!r}: unsupported type {tp!r}")  # a programming error, not input


def validate_fields(obj: Any) -> None:
    """Check (and normalise in place) every field of dataclass ``obj`` against its hint and bounds.

    Raises:
        ValueError: For the first bad field, naming it.
    """
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = check_typed(f.name, hints[f.name], getattr(obj, f.name), field_bounds(f))
        object.__setattr__(obj, f.name, value)  # also works for frozen dataclasses


def with_needs(needs: dict, env_kwargs: dict, where: str = "the env") -> dict:
    """``env_kwargs`` plus the keywords a controller ``needs``
    (:func:`flipper_rl.agents.policies.load.controller_factory`): the one merge of the two, so that a
    keyword both give is accepted where they agree and refused where not.

    Raises:
        ValueError: A keyword both give with different values, naming it, both values and ``where``.
    """
    def same(a, b) -> bool:  # a tuple and a list of the same items agree (JSON configs give lists)
        return list(a) == list(b) if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) else a == b

    clash = sorted(k for k in set(needs) & set(env_kwargs) if not same(needs[k], env_kwargs[k]))
    if clash:
        raise ValueError(f"{where} sets {', '.join(f'{k}={env_kwargs[k]!r}' for k in clash)}, but the controller "
                         f"needs {', '.join(f'{k}={needs[k]!r}' for k in clash)}")
    return {**env_kwargs, **needs}
