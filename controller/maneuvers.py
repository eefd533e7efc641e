"""Reference manoeuvres as :class:`~controller.paths.ReferencePath` objects.

All paths start heading along +X; X, Y in metres, left (+Y) positive. ``ds`` is the spacing of
the points (arc length, or X for the graph-type paths).

* ``"dlc"``: the double lane change of the paper's lineage (textbook example):
  ``Y = dy1/2 (1 + tanh z1) - dy2/2 (1 + tanh z2)``, ``z_i = shape/dx_i (X - Xs_i) - shape/2``,
  heading ``atan(dY/dX)`` and curvature analytic. The formula is asymptotically straight:
  |Y| < 2.5 mm for X <= 0 (run-up) and Y is within 1e-4 m of its final -1.65 m for X >= 110
  (run-out); beyond ``x_start``/``x_end`` the path continues straight.
* ``"lane_change"``: single lane change by ``offset`` (default 3.5 m to the left) with the
  profile ``Y = offset/2 (1 + tanh(4 (X - x_center) / length))``: centred at ``x_center``
  (default 50 m), 1.8 % to 98.2 % of the offset within ``length`` (default 30 m).
* ``"circle"``: circle of ``radius`` (default 30 m; the radius of the paper's Fig. 2 is not
  stated) through the origin with heading +X, centre (0, +radius) for ``direction="left"``
  (counter-clockwise) or (0, -radius) for ``"right"``; closed.
* ``"iso3888_1"``: centre line of the ISO 3888-1 double lane change course: lanes of
  15 m (width 1.1 w + 0.25), gap 30 m, 25 m (width 1.2 w + 0.25, centre offset
  (1.2 w + 0.25)/2 + 3.5 m), gap 25 m, 15 m (width 1.3 w + 0.25, centre offset
  (0.2 w)/2 so that the right edges of the first and last lanes line up), w = vehicle width
  (default 1.8 m). The entry lane starts at X = ``x_entry`` (default 0); the centre line is
  straight inside the lanes and changes with a C2 quintic (smoothstep) over each gap.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable

import numpy as np

from controller.paths import ReferencePath
from controller.validation import check_real

__all__ = ["MANEUVERS", "make_maneuver", "dlc_lateral", "iso3888_1_geometry"]


def dlc_lateral(
    X: np.ndarray,
    shape: float = 2.4,
    dx1: float = 25.0,
    dx2: float = 21.95,
    dy1: float = 4.05,
    dy2: float = 5.7,
    xs1: float = 27.19,
    xs2: float = 56.46,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lineage DLC: return ``Y(X)``, ``dY/dX`` and ``d2Y/dX2``."""
    X = np.asarray(X, dtype=float)
    z1 = shape / dx1 * (X - xs1) - shape / 2.0
    z2 = shape / dx2 * (X - xs2) - shape / 2.0
    t1, t2 = np.tanh(z1), np.tanh(z2)
    sech1, sech2 = 1.0 - t1 * t1, 1.0 - t2 * t2  # sech^2
    k1, k2 = shape / dx1, shape / dx2
    y = dy1 / 2.0 * (1.0 + t1) - dy2 / 2.0 * (1.0 + t2)
    dy = dy1 / 2.0 * k1 * sech1 - dy2 / 2.0 * k2 * sech2
    ddy = -dy1 * k1 * k1 * sech1 * t1 + dy2 * k2 * k2 * sech2 * t2
    return y, dy, ddy


def _graph_path(
    X: np.ndarray, y: np.ndarray, dy: np.ndarray, ddy: np.ndarray, name: str
) -> ReferencePath:
    heading = np.arctan(dy)
    curvature = ddy / (1.0 + dy * dy) ** 1.5
    return ReferencePath(X, y, heading=heading, curvature=curvature, name=name)


def _x_grid(x_start: float, x_end: float, ds: float) -> np.ndarray:
    _positive("ds", ds)
    if check_real("x_start", x_start) >= check_real("x_end", x_end):
        raise ValueError(f"need finite x_start < x_end, got x_start={x_start}, x_end={x_end}")
    n = int(math.ceil((x_end - x_start) / ds)) + 1
    return np.linspace(x_start, x_end, max(n, 2))


def dlc(
    *,
    x_start: float = -20.0,
    x_end: float = 160.0,
    ds: float = 0.1,
    shape: float = 2.4,
    dx1: float = 25.0,
    dx2: float = 21.95,
    dy1: float = 4.05,
    dy2: float = 5.7,
    xs1: float = 27.19,
    xs2: float = 56.46,
) -> ReferencePath:
    """Double lane change of the textbook lineage (see module docstring)."""
    for name, value in (("shape", shape), ("dx1", dx1), ("dx2", dx2)):
        _positive(name, value)
    X = _x_grid(x_start, x_end, ds)
    y, dy, ddy = dlc_lateral(X, shape, dx1, dx2, dy1, dy2, xs1, xs2)
    return _graph_path(X, y, dy, ddy, "dlc")


def lane_change(
    *,
    offset: float = 3.5,
    x_center: float = 50.0,
    length: float = 30.0,
    x_start: float = -20.0,
    x_end: float = 160.0,
    ds: float = 0.1,
) -> ReferencePath:
    """Single lane change ``Y = offset/2 (1 + tanh(4 (X - x_center)/length))``."""
    _positive("length", length)
    if check_real("offset", offset) == 0:
        raise ValueError(f"offset must be finite and non-zero, got {offset}")
    X = _x_grid(x_start, x_end, ds)
    k = 4.0 / length
    t = np.tanh(k * (X - x_center))
    sech2 = 1.0 - t * t
    y = offset / 2.0 * (1.0 + t)
    dy = offset / 2.0 * k * sech2
    ddy = -offset * k * k * sech2 * t
    return _graph_path(X, y, dy, ddy, "lane_change")


def circle(*, radius: float = 30.0, direction: str = "left", ds: float = 0.1) -> ReferencePath:
    """Closed circle through the origin with initial heading +X."""
    _positive("radius", radius)
    _positive("ds", ds)
    if direction not in ("left", "right"):
        raise ValueError(f"direction must be 'left' or 'right', got {direction!r}")
    sign = 1.0 if direction == "left" else -1.0
    n = max(int(math.ceil(2.0 * math.pi * radius / ds)), 8)
    theta = np.arange(n) * (2.0 * math.pi / n)
    x = radius * np.sin(theta)
    y = sign * radius * (1.0 - np.cos(theta))
    return ReferencePath(
        x,
        y,
        closed=True,
        heading=sign * theta,
        curvature=np.full(n, sign / radius),
        name="circle",
    )


def iso3888_1_geometry(vehicle_width: float = 1.8) -> dict[str, float]:
    """Lane widths and centre offsets of the ISO 3888-1 course for a vehicle width [m]."""
    _positive("vehicle_width", vehicle_width)
    w_a = 1.1 * vehicle_width + 0.25
    w_b = 1.2 * vehicle_width + 0.25
    w_c = 1.3 * vehicle_width + 0.25
    return {
        "width_a": w_a,
        "width_b": w_b,
        "width_c": w_c,
        "offset_b": w_b / 2.0 + 3.5,
        "offset_c": (w_c - w_a) / 2.0,
        "length_a": 15.0,
        "gap_ab": 30.0,
        "length_b": 25.0,
        "gap_bc": 25.0,
        "length_c": 15.0,
    }


def iso3888_1(
    *,
    vehicle_width: float = 1.8,
    x_entry: float = 0.0,
    direction: str = "left",
    x_start: float = -20.0,
    x_end: float = 160.0,
    ds: float = 0.1,
) -> ReferencePath:
    """Centre line of the ISO 3888-1 double lane change course (see module docstring)."""
    if direction not in ("left", "right"):
        raise ValueError(f"direction must be 'left' or 'right', got {direction!r}")
    g = iso3888_1_geometry(vehicle_width)
    sign = 1.0 if direction == "left" else -1.0
    x1 = x_entry + g["length_a"]  # gap A->B starts
    x2 = x1 + g["gap_ab"]  # lane B starts
    x3 = x2 + g["length_b"]  # gap B->C starts
    x4 = x3 + g["gap_bc"]  # lane C starts
    X = _x_grid(x_start, x_end, ds)
    y = np.zeros_like(X)
    dy = np.zeros_like(X)
    ddy = np.zeros_like(X)
    for xa, xb, ya, yb in ((x1, x2, 0.0, g["offset_b"]), (x3, x4, g["offset_b"], g["offset_c"])):
        length = xb - xa
        t = np.clip((X - xa) / length, 0.0, 1.0)
        h = yb - ya
        inside = (X > xa) & (X < xb)
        y = np.where(X >= xa, ya + h * (10 * t**3 - 15 * t**4 + 6 * t**5), y)
        dy = np.where(inside, h / length * (30 * t**2 - 60 * t**3 + 30 * t**4), dy)
        ddy = np.where(inside, h / length**2 * (60 * t - 180 * t**2 + 120 * t**3), ddy)
    return _graph_path(X, sign * y, sign * dy, sign * ddy, "iso3888_1")


MANEUVERS: dict[str, Callable[..., ReferencePath]] = {
    "dlc": dlc,
    "lane_change": lane_change,
    "circle": circle,
    "iso3888_1": iso3888_1,
}


def make_maneuver(name: str, **params: float | str) -> ReferencePath:
    """Build the reference path of a named manoeuvre (see module docstring for geometry).

    Raises:
        ValueError: unknown manoeuvre name or parameter (the message lists the valid ones).
    """
    if name not in MANEUVERS:
        raise ValueError(f"unknown maneuver {name!r}; valid names are {sorted(MANEUVERS)}")
    builder = MANEUVERS[name]
    valid = list(inspect.signature(builder).parameters)
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown} for maneuver {name!r}; valid: {valid}")
    return builder(**params)


def _positive(name: str, value: float) -> None:
    check_real(name, value, positive=True)
