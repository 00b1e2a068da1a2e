"""The one rule for a scene's numbers, 1D and 2D, train.py and reference.py alike: finite, and in physical range.

A NaN passes `g <= 0` (every comparison with NaN is false) and an infinite t_max passes `t_max > 0`, so each check
asks for what is valid (`math.isfinite(v) and v > 0`) rather than excluding what is not. Errors are ValueError with
one line naming the `case.*` key; the entry points turn them into exit status 2.
"""
from __future__ import annotations

import math
from typing import Any


def number(key: str, value: Any) -> float:
    """`value` as a finite float, or ValueError naming case.<key> (strings, booleans, None, NaN and inf refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:  # numpy scalars and the like
            import numpy as np

            if isinstance(value, np.generic) and not isinstance(value, np.bool_):
                value = value.item()
            else:
                raise TypeError
        except (ImportError, TypeError):
            raise ValueError(f"case.{key} must be a finite number, got {value!r}") from None
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"case.{key} must be a finite number, got {value}")
    return value


def positive(key: str, value: Any, unit: str = "") -> float:
    """A finite number > 0 (a length, a time, a density, gravity, an aspect ratio)."""
    v = number(key, value)
    if not v > 0:
        raise ValueError(f"case.{key} must be a finite number > 0{(' ' + unit) if unit else ''}, got {v}")
    return v


def angle(key: str, value_deg: Any, low_open: bool = False) -> float:
    """An angle in degrees in [0, 90) ((0, 90) when low_open), returned in radians."""
    v = number(key, value_deg)
    ok = (0.0 < v if low_open else 0.0 <= v) and v < 90.0
    if not ok:
        raise ValueError(f"case.{key} must be in {'(0' if low_open else '[0'}, 90) degrees, got {v}")
    return math.radians(v)
