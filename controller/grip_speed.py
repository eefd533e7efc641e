"""The target speed capped by what the prediction model's tyres can give.

With saturating tyres (a finite ``VehicleParams.mu``, :mod:`controller.tyres`) the model's
lateral acceleration cannot exceed ``mu g`` (both axles peak at ``mu`` times their static
load). Steering alone cannot keep a car on a path that asks for more, so the speed loop's
target is capped: the per-sample controller drives ``min(profile(s), grip(s))``, where
``grip`` is the fastest profile along the path (:func:`controller.speed_planner.plan_speed`)
within

* the lateral limit ``f mu g``, ``f`` = :data:`GRIP_FRACTION` (a margin for what the model
  does not know: load transfer under braking, combined slip);
* braking and driving limits ``min(f mu g, the speed loop's own acceleration limits)``,
  combined with the lateral one in the friction ellipse, so the car brakes before a corner
  the profile takes too fast, not in it.

The cap is worked out once, when the controller is built, as a new piecewise-linear profile
(the original's nodes, nodes every :data:`NODE_SPACING` m and the crossings of the two), so
the C controller and its Python reference drive the same target. Where the profile is
within the grip (every lap planned at 6 m/s^2 on the default plant) the cap leaves it exactly
as it was; with linear tyres (``mu = inf``) there is no cap.
"""

from __future__ import annotations

import math

import numpy as np

from controller.accel_limits import AccelLimits
from controller.params import VehicleParams
from controller.paths import ReferencePath
from controller.speed import SpeedController
from controller.speed_planner import plan_speed
from controller.speed_profile import SpeedProfile
from controller.tyres import G

__all__ = ["GRIP_FRACTION", "NODE_SPACING", "deepest_cut", "grip_limited", "target_speed"]

GRIP_FRACTION = 0.9  # f: the share of the model's grip mu g the target may ask for
NODE_SPACING = 2.0  # m, the grid of the grip profile's nodes


def grip_limited(
    speed: SpeedProfile,
    path: ReferencePath,
    vehicle: VehicleParams,
    accel_limits: tuple[float, float] | None,
) -> SpeedProfile:
    """``speed`` capped by the grip of ``vehicle``'s tyres along ``path`` (module docstring);
    ``accel_limits``: the speed loop's (min, max) acceleration [m/s^2], ``None`` when the
    plant takes no longitudinal command (the speed cannot be changed: no cap)."""
    if math.isinf(vehicle.mu) or accel_limits is None:
        return speed
    key = (vehicle.mu, GRIP_FRACTION, tuple(accel_limits), path)
    if getattr(speed, "grip_key", None) == key:  # capped already (by the same grip)
        return speed
    a_grip = GRIP_FRACTION * vehicle.mu * G
    limits = AccelLimits(
        lateral=a_grip, accel=min(a_grip, accel_limits[1]), decel=min(a_grip, -accel_limits[0]),
        max_speed=float(np.max(speed.speed)),
    )  # fmt: skip
    length = path.length
    grid = np.linspace(0.0, length, max(int(math.ceil(length / NODE_SPACING)), 2) + 1)
    own = speed.s[(speed.s > 0.0) & (speed.s < length)]
    inner = np.union1d(grid, own)
    grip = plan_speed(path, limits, s_nodes=inner).speed
    outer = speed.s[(speed.s < 0.0) | (speed.s > length)]  # beyond an open path's ends
    s = np.union1d(inner, outer)
    cap = np.full(s.size, np.inf)
    cap[np.searchsorted(s, inner)] = grip
    original = _values(speed, s)
    if np.all(original <= cap):
        return speed
    capped = SpeedProfile(*_lower_envelope(s, original, cap), period=speed.period)
    capped.grip_key = key
    return capped


def target_speed(
    speed: SpeedProfile,
    path: ReferencePath,
    vehicle: VehicleParams,
    speed_controller: SpeedController | None,
) -> SpeedProfile:
    """The target a per-sample controller drives: ``speed`` capped by ``vehicle``'s grip
    within the limits of its ``speed_controller`` (``None``: the plant's speed is not
    commanded, no cap)."""
    limits = speed_controller.accel_limits if speed_controller is not None else None
    return grip_limited(speed, path, vehicle, limits)


def deepest_cut(original: SpeedProfile, capped: SpeedProfile) -> tuple[float, float, float]:
    """Where the cap lowers ``original`` most: arc length [m], the original's and the capped
    speed there [m/s] (at the capped profile's nodes)."""
    cut = _values(original, capped.s) - capped.speed
    i = int(np.argmax(cut))
    return float(capped.s[i]), float(capped.speed[i] + cut[i]), float(capped.speed[i])


def _values(speed: SpeedProfile, s: np.ndarray) -> np.ndarray:
    """The profile at the arc lengths ``s`` [m] (as :meth:`SpeedProfile.__call__`)."""
    x = s % speed.period if speed.period is not None else s
    return np.interp(x, speed.s, speed.speed)


def _lower_envelope(s: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and values of ``min(a, b)`` of two functions linear between the nodes ``s``
    (``b`` may be inf): the crossings inside a segment become nodes."""
    d = a - b  # -inf where b is (no cap beyond an open path's ends): no crossing there
    finite = np.isfinite(d)
    d0, d1 = np.where(finite, d, 0.0)[:-1], np.where(finite, d, 0.0)[1:]
    cross = np.flatnonzero(finite[:-1] & finite[1:] & (d0 * d1 < 0.0))
    w = d0[cross] / (d0[cross] - d1[cross])
    s_cross = s[cross] + w * (s[cross + 1] - s[cross])
    v_cross = a[cross] + w * (a[cross + 1] - a[cross])
    keep = (s_cross > s[cross]) & (s_cross < s[cross + 1])
    s_all = np.concatenate((s, s_cross[keep]))
    v_all = np.concatenate((np.minimum(a, b), v_cross[keep]))
    order = np.argsort(s_all, kind="stable")
    return s_all[order], v_all[order]
