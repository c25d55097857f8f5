"""Controller names with a suffix (``NAME+guard``, ``NAME+edge``, ``DIR+native``): the one rule that splits them."""

from __future__ import annotations

from typing import Any


def split_suffix(spec: Any, suffix: str) -> tuple[Any, bool]:
    """(``spec`` without ``suffix``, True) for a string ending in ``suffix`` after a name of its own; else
    (``spec``, False): ``"+guard"`` alone names no controller, and a non-string spec is passed on as it is."""
    if isinstance(spec, str) and spec.endswith(suffix) and len(spec) > len(suffix):
        return spec[:-len(suffix)], True
    return spec, False
