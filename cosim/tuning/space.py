"""The search domain of the horizons: integer (Np, Nc) with Nc <= Np.

Ranges are inclusive pairs ``(low, high)`` of positive integers.  The domain is::

    D = {(np, nc) integers : np_low <= np <= np_high, nc_low <= nc <= nc_high, nc <= np}

Search parametrisations
-----------------------
``search="fraction"`` (default): the optimizers search ``[max(np_low, nc_low), np_high] x
[0, 1]`` with Np an integer variable and ``v`` a real one; :meth:`HorizonSpace.decode` maps
``(Np, v)`` to the candidate with Nc a fraction of what that Np allows, in equal bins over
``[nc_low, min(nc_high, Np)]`` (``Nc = nc_low + v (min(nc_high, Np) - nc_low)``, binned).
Every point of the box is a candidate of ``D`` without repair, so no region of the box folds
onto the diagonal Nc = Np, and the Nc axis is normalised.  The optimizers apply ``decode``
before their cache, so every evaluation they count is a distinct candidate.

``search="unit"``: the same with Np normalised too, the unit square, ``u`` picking Np in
equal bins.  Measured on the stored grids it finds the optimum less often than
``"fraction"``: the sparrow search's alarm and starving-scrounger moves are N(0, 1) steps,
one Np cell wide on the Np axis but the whole width of a unit axis (see ``docs/tuning.md``).

``search="box"`` (paper-literal): the optimizers search ``[np_low, np_high] x [nc_low,
nc_high]`` with both variables integer; :meth:`HorizonSpace.to_candidate` rounds each
coordinate half up, clips it to its range, then clips Nc to Np.  If that puts Nc below its
range (only possible when Np < nc_low), both become ``nc_low``.  The repair happens after the
optimizer's cache, so many box points share one candidate (with the default ranges 325 of the
1680 box points fold onto 25 diagonal cells); the store evaluates each candidate once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.tuning.errors import TuningInputError

Range = tuple[int, int]
SEARCHES = ("fraction", "unit", "box")


def parse_range(text: str, name: str = "range") -> Range:
    """Parse ``"LOW:HIGH"`` or ``"LOW,HIGH"`` (inclusive) as given on the command line."""
    if not isinstance(text, str):
        raise TuningInputError(f"{name} must be text like '5:40', got {text!r}")
    for sep in (":", ","):
        if sep in text:
            parts = text.split(sep)
            break
    else:
        parts = [text, text]
    if len(parts) != 2:
        raise TuningInputError(f"{name} {text!r} must be LOW:HIGH, e.g. '5:40'")
    try:
        low, high = (int(p.strip()) for p in parts)
    except ValueError:
        raise TuningInputError(
            f"{name} {text!r} must be LOW:HIGH with integer ends, e.g. '5:40'"
        ) from None
    return check_range((low, high), name)


def _as_int(value: Any, what: str) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise TuningInputError(f"{what} must be an integer, got {value!r}")
    if isinstance(value, (int, np.integer)):
        return int(value)
    if (
        isinstance(value, (float, np.floating))
        and math.isfinite(value)
        and float(value).is_integer()
    ):
        return int(value)
    raise TuningInputError(f"{what} must be an integer, got {value!r}")


def check_range(value: Any, name: str = "range") -> Range:
    """``value`` as an inclusive ``(low, high)`` pair of integers >= 1, or a clear error.

    Accepts a pair or a Python ``range`` (whose stop is exclusive, as usual).
    """
    if isinstance(value, range):
        if value.step != 1:
            raise TuningInputError(f"{name} {value!r} must have step 1")
        if len(value) == 0:
            raise TuningInputError(f"{name} {value!r} is empty")
        value = (value.start, value.stop - 1)
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence | np.ndarray):
        raise TuningInputError(f"{name} must be a (low, high) pair of integers, got {value!r}")
    if len(value) == 0:
        raise TuningInputError(f"{name} is empty; expected a (low, high) pair of integers")
    if len(value) != 2:
        raise TuningInputError(
            f"{name} must be a (low, high) pair of integers, got {len(value)} values {value!r}"
        )
    low = _as_int(value[0], f"{name} low end")
    high = _as_int(value[1], f"{name} high end")
    if low < 1:
        raise TuningInputError(f"{name} ({low}, {high}) must start at 1 or more, got {low}")
    if low > high:
        raise TuningInputError(
            f"{name} ({low}, {high}) is inverted or empty: low end {low} > high end {high}"
        )
    return low, high


def validate_ranges(np_range: Any, nc_range: Any) -> tuple[Range, Range]:
    """Check an Np and an Nc range and return them as ``(low, high)`` integer pairs.

    Raises :class:`TuningInputError` (a ``ValueError``) for an empty or inverted range,
    non-integer ends, ends below 1, and an Nc range entirely above the Np range (no candidate
    would satisfy Nc <= Np).
    """
    np_lo, np_hi = check_range(np_range, "Np range")
    nc_lo, nc_hi = check_range(nc_range, "Nc range")
    if nc_lo > np_hi:
        raise TuningInputError(
            f"Nc range ({nc_lo}, {nc_hi}) lies above the Np range ({np_lo}, {np_hi}): "
            "no candidate satisfies Nc <= Np"
        )
    return (np_lo, np_hi), (nc_lo, nc_hi)


@dataclass(frozen=True)
class HorizonSpace:
    """The integer (Np, Nc) domain with Nc <= Np and how optimizers search it.

    See the module docstring for the two ``search`` parametrisations.
    """

    np_range: Range
    nc_range: Range
    search: str = "fraction"

    def __post_init__(self) -> None:
        np_range, nc_range = validate_ranges(self.np_range, self.nc_range)
        object.__setattr__(self, "np_range", np_range)
        object.__setattr__(self, "nc_range", nc_range)
        if self.search not in SEARCHES:
            raise TuningInputError(
                f"search must be one of {', '.join(SEARCHES)}, got {self.search!r}"
            )

    @property
    def decodes(self) -> bool:
        """True when optimizers must map points with :meth:`decode` before their cache."""
        return self.search != "box"

    @property
    def bounds(self) -> list[tuple[float, float]]:
        """The optimizers' search box for this parametrisation (see the module docstring)."""
        if self.search == "unit":
            return [(0.0, 1.0), (0.0, 1.0)]
        if self.search == "fraction":
            return [(float(max(self.np_range[0], self.nc_range[0])), float(self.np_range[1])),
                    (0.0, 1.0)]  # fmt: skip
        return [tuple(map(float, self.np_range)), tuple(map(float, self.nc_range))]

    @property
    def integrality(self) -> np.ndarray:
        """Integer search variables (scipy's convention): Np except in the unit square, Nc in
        the box."""
        return np.array([self.search != "unit", self.search == "box"])

    def decode(self, x: Sequence[float] | np.ndarray) -> np.ndarray:
        """The candidate of a search point as the array ``[Np, Nc]`` (integral floats)."""
        c = self.to_candidate(x)
        return np.array([c["np"], c["nc"]], dtype=float)

    def candidate(self, point: Sequence[float] | np.ndarray) -> dict[str, int]:
        """The candidate dict of a decoded point ``[Np, Nc]``, checked to lie in the domain."""
        x = _check_point(point)
        c = {"np": int(x[0]), "nc": int(x[1])}
        if not np.array_equal(x, [c["np"], c["nc"]]) or c not in self:
            raise TuningInputError(f"{x.tolist()} is not an (Np, Nc) candidate of {self}")
        return c

    def to_candidate(self, x: Sequence[float] | np.ndarray) -> dict[str, int]:
        """Map a search point to the candidate ``{"np": ..., "nc": ...}`` in the domain."""
        x = _check_point(x)
        if self.decodes:
            return self._from_fraction(x)
        (np_lo, np_hi), (nc_lo, nc_hi) = self.np_range, self.nc_range
        n_p = min(max(int(math.floor(x[0] + 0.5)), np_lo), np_hi)
        n_c = min(max(int(math.floor(x[1] + 0.5)), nc_lo), nc_hi)
        n_c = min(n_c, n_p)
        if n_c < nc_lo:
            n_p = n_c = nc_lo
        return {"np": n_p, "nc": n_c}

    def _from_fraction(self, x: np.ndarray) -> dict[str, int]:
        (np_lo, np_hi), (nc_lo, nc_hi) = self.np_range, self.nc_range
        low = max(np_lo, nc_lo)
        if self.search == "unit":
            n_p = _bin(x[0], low, np_hi)
        else:
            n_p = min(max(int(math.floor(x[0] + 0.5)), low), np_hi)
        return {"np": n_p, "nc": _bin(x[1], nc_lo, min(nc_hi, n_p))}

    def candidates(self) -> list[dict[str, int]]:
        """Every candidate of the domain, Np-major then Nc ascending."""
        (np_lo, np_hi), (nc_lo, nc_hi) = self.np_range, self.nc_range
        return [
            {"np": n_p, "nc": n_c}
            for n_p in range(np_lo, np_hi + 1)
            for n_c in range(nc_lo, min(nc_hi, n_p) + 1)
        ]

    def __len__(self) -> int:
        return len(self.candidates())

    @staticmethod
    def run_cost(candidate: dict[str, Any]) -> tuple[int, int]:
        """A key that orders candidates by their closed-loop run time: the prediction
        horizon first (prediction, condensing), then the control horizon (QP size)."""
        return int(candidate["np"]), int(candidate["nc"])

    def __contains__(self, candidate: object) -> bool:
        if not isinstance(candidate, dict) or set(candidate) != {"np", "nc"}:
            return False
        n_p, n_c = candidate["np"], candidate["nc"]
        (np_lo, np_hi), (nc_lo, nc_hi) = self.np_range, self.nc_range
        return np_lo <= n_p <= np_hi and nc_lo <= n_c <= nc_hi and n_c <= n_p


def _check_point(x: Sequence[float] | np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float).ravel()
    if x.shape != (2,):
        raise TuningInputError(f"a horizon point has 2 coordinates (Np, Nc), got {x.size}")
    if not np.all(np.isfinite(x)):
        raise TuningInputError(f"a horizon point must be finite, got {x.tolist()}")
    return x


def _bin(u: float, low: int, high: int) -> int:
    """The integer of ``low..high`` whose equal-width bin of ``[0, 1]`` holds ``u`` (clipped)."""
    n = high - low + 1
    return low + min(max(int(math.floor(u * n)), 0), n - 1)
