"""Checks of the numbers an optimizer setting takes: one wording for the whole package.

Each check returns the value converted (``float`` or ``int``) or raises one line naming the
setting, what was expected and what was given (``pop_size must be an integer >= 2; got 1``):
``TypeError`` for a value of the wrong type, ``ValueError`` for a number out of range. ``bool``
is never a number. The package stands alone (no import of the controller or the master), so
it keeps its own checks, in scipy's wording.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["check_fraction", "check_int", "check_real", "is_real"]


def is_real(value: object) -> bool:
    """A real number (int, float, numpy scalar), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _shown(value: object) -> str:
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return repr(int(value))
    return repr(float(value)) if is_real(value) else repr(value)


def check_real(
    name: str, value: object, *, positive: bool = False, nonnegative: bool = False
) -> float:
    """``value`` as a finite float, ``> 0`` with ``positive``, ``>= 0`` with ``nonnegative``."""
    expected = "a finite number" + (" > 0" if positive else " >= 0" if nonnegative else "")
    if not is_real(value):
        raise TypeError(f"{name} must be {expected}; got {_shown(value)}")
    if not math.isfinite(value) or (positive and value <= 0) or (nonnegative and value < 0):
        raise ValueError(f"{name} must be {expected}; got {_shown(value)}")
    return float(value)


def check_int(name: str, value: object, minimum: int) -> int:
    """``value`` as an int ``>= minimum`` (numpy integers too; not bool, not 3.0)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer >= {minimum}; got {_shown(value)}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {_shown(value)}")
    return int(value)


def check_fraction(
    name: str, value: object, *, low: float = 0.0, high: float = 1.0, closed: bool = False
) -> float:
    """``value`` as a float in ``(low, high]`` (``[low, high]`` with ``closed``)."""
    interval = f"{'[' if closed else '('}{low:g}, {high:g}]"
    if not is_real(value):
        raise TypeError(f"{name} must be a number in {interval}; got {_shown(value)}")
    if not ((low <= value if closed else low < value) and value <= high):
        raise ValueError(f"{name} must be a number in {interval}; got {_shown(value)}")
    return float(value)
