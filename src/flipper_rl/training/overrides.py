"""Changing a run config by field: a field's dotted path, typed replacements, ``--set name=value``.

A field is named by its dotted path (``agent.network.hidden``) or by its leaf name where that is
unique across the sections (``hidden``); :func:`resolve` says which. :func:`replace_fields` takes
typed values, :func:`apply_sets` the command line's ``name=value`` strings, parsed by the field's
type (:func:`parse_value`); both return a new, re-validated config.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Any, Literal, Protocol, TypeVar

from flipper_rl.validation import describe_type, optional_inner


class Sectioned(Protocol):
    """What this module uses of a :class:`~flipper_rl.training.config.RunConfig`, named by shape: the
    config module imports this one, so naming its class here would make the two import each other."""

    algo: str
    env: Any
    loop: Any
    agent: Any

    def leaves(self) -> dict[str, tuple[Any, dataclasses.Field]]: ...


Config = TypeVar("Config", bound=Sectioned)


def is_tuple(tp: Any) -> bool:
    """``tp`` is a tuple type, or an optional one (JSON gives such fields as lists)."""
    inner = optional_inner(tp)
    return typing.get_origin(inner if inner is not None else tp) is tuple


def resolve(cfg: Sectioned, name: str) -> str:
    """The dotted path of field ``name`` (a path, or a leaf name unique across the sections).

    Raises:
        ValueError: An unknown or ambiguous name, listing the allowed ones.
    """
    leaves = cfg.leaves()
    if name in leaves:
        return name
    matches = [path for path in leaves if path.rsplit(".", 1)[-1] == name]
    if len(matches) == 1:
        return matches[0]
    if matches:
        raise ValueError(f"config field {name!r} is ambiguous: use one of {matches}")
    short = sorted({p.rsplit(".", 1)[-1] for p in leaves})
    raise ValueError(f"unknown config field {name!r} for algo={cfg.algo!r}; allowed: {', '.join(short)}")


def replace_fields(cfg: Config, changes: dict[str, Any]) -> Config:
    """A copy of ``cfg`` with typed ``changes`` (by name or dotted path), re-validated."""
    by_path = {resolve(cfg, name): value for name, value in changes.items()}

    def rebuild(obj: Any, prefix: str) -> Any:
        updates = {}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            path = prefix + f.name
            if dataclasses.is_dataclass(value):
                if any(p.startswith(path + ".") for p in by_path):
                    updates[f.name] = rebuild(value, path + ".")
            elif path in by_path:
                updates[f.name] = by_path[path]
        return dataclasses.replace(obj, **updates) if updates else obj

    return dataclasses.replace(cfg, env=rebuild(cfg.env, "env."), loop=rebuild(cfg.loop, "loop."),
                               agent=rebuild(cfg.agent, "agent."))


def apply_sets(cfg: Config, sets: list[str]) -> Config:
    """Apply ``["name=value", ...]`` (values parsed by the field's type) to a copy of ``cfg``."""
    leaves = cfg.leaves()
    changes: dict[str, Any] = {}
    for item in sets:
        name, sep, text = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects name=value, got {item!r}")
        path = resolve(cfg, name.strip())
        owner, f = leaves[path]
        changes[path] = parse_value(path, typing.get_type_hints(type(owner))[f.name], text.strip())
    return replace_fields(cfg, changes)


def parse_value(name: str, tp: Any, text: str) -> Any:
    """Parse command-line ``text`` as field ``name`` of type ``tp`` (range checks come after).

    Raises:
        ValueError: Naming the field, the text and the expected type.
    """
    inner = optional_inner(tp)
    if inner is not None:
        return None if text.lower() in ("none", "null") else parse_value(name, inner, text)
    try:
        if typing.get_origin(tp) is Literal:
            if text not in typing.get_args(tp):
                raise ValueError
            return text
        if tp is bool:
            lowered = text.lower()
            if lowered not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return lowered in ("true", "1", "yes")
        if tp is int:
            number = float(text.replace("_", ""))
            if not number.is_integer():
                raise ValueError
            return int(number)
        if tp is float:
            return float(text)
        if is_tuple(tp):
            # "a,b" or a JSON list ["a", "b"] (what the run's config.json writes); each item read from its text,
            # stripped, as a comma-separated one is (a JSON 64.5 is refused as "64.5" is, not cut to 64)
            elem = typing.get_args(tp)[0] if typing.get_args(tp) else int
            items = json.loads(text) if text.lstrip().startswith("[") else text.split(",")
            if not isinstance(items, list) or any(x is None or isinstance(x, (list, dict, bool)) for x in items):
                raise ValueError
            return tuple(elem(str(x).strip()) for x in items if str(x).strip())
        if tp is dict or typing.get_origin(tp) is dict:
            value = json.loads(text)
            if not isinstance(value, dict):
                raise ValueError
            return value
        return text
    except (ValueError, OverflowError):
        raise ValueError(f"config field {name!r}: cannot use {text!r}; expected {describe_type(tp)}") from None
