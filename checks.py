"""Field checks for options dataclasses: each raises :class:`OptionsError` naming field and value.

Called from ``__post_init__``; every check returns nothing and reads like the rule it enforces
(``positive(self, "max_error_px")``), so an options class lists its rules in a few lines.
Booleans are refused where numbers are expected (``True`` is an ``int`` to Python, never a
count or a threshold to a user).
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

import numpy as np

from quadavoid.errors import OptionsError


def _value(obj: Any, name: str) -> Any:
    return getattr(obj, name)


def is_number(value: Any) -> bool:
    """A real number (int or float, numpy scalars included), not a bool."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def finite(obj: Any, name: str) -> float:
    """The field is a finite real number; returns it as a float."""
    v = _value(obj, name)
    if not is_number(v) or not math.isfinite(v):
        raise OptionsError(name, f"must be a finite number, got {v!r}")
    return float(v)


def positive(obj: Any, name: str) -> None:
    """The field is a finite number > 0."""
    if not finite(obj, name) > 0:
        raise OptionsError(name, f"must be > 0, got {_value(obj, name)!r}")


def non_negative(obj: Any, name: str) -> None:
    """The field is a finite number >= 0."""
    if not finite(obj, name) >= 0:
        raise OptionsError(name, f"must be >= 0, got {_value(obj, name)!r}")


def in_range(
    obj: Any, name: str, low: float, high: float, *, low_open: bool = False, high_open: bool = False
) -> None:
    """The field is a finite number in [low, high] (either end open on request)."""
    v = finite(obj, name)
    ok = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    if not ok:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise OptionsError(name, f"must be in {interval}, got {_value(obj, name)!r}")


def probability(obj: Any, name: str) -> None:
    """The field is a probability in [0, 1]."""
    in_range(obj, name, 0.0, 1.0)


def integer(obj: Any, name: str, *, minimum: int | None = None) -> None:
    """The field is an int (not a bool, not a float), at least ``minimum`` if given."""
    v = _value(obj, name)
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer):
        raise OptionsError(name, f"must be an integer, got {v!r}")
    if minimum is not None and v < minimum:
        raise OptionsError(name, f"must be >= {minimum}, got {v}")


def one_of(obj: Any, name: str, choices: Collection[Any]) -> None:
    """The field is one of ``choices``."""
    v = _value(obj, name)
    if v not in choices:
        raise OptionsError(name, f"must be one of {tuple(choices)}, got {v!r}")


def boolean(obj: Any, name: str) -> None:
    """The field is a bool."""
    v = _value(obj, name)
    if not isinstance(v, bool | np.bool_):
        raise OptionsError(name, f"must be true or false, got {v!r}")


def vector(obj: Any, name: str, n: int) -> None:
    """The field is a tuple of ``n`` finite numbers (None is allowed: check it before)."""
    v = _value(obj, name)
    if (
        not isinstance(v, tuple | list)
        or len(v) != n
        or not all(is_number(x) and math.isfinite(x) for x in v)
    ):
        raise OptionsError(name, f"must be {n} finite numbers, got {v!r}")
