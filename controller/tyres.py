"""The prediction model's axle forces: linear, or saturating (a simplified Magic Formula).

Per axle, with ``K = 2 Cc`` the axle's cornering stiffness (two tyres, ``VehicleParams.Ccf``
or ``Ccr`` per tyre), ``D = mu Fz`` its peak force (``VehicleParams.mu`` times the axle's
static load ``Fz``: ``m g lr / L`` front, ``m g lf / L`` rear) and ``C`` the shape factor
(``VehicleParams.tyre_shape``, 1 < C < 2)::

    F(alpha) = D sin(C atan(B alpha)),   B = K / (C D)

Its slope at zero slip is ``B C D = K`` (the linear model's), its peak ``D`` at the slip
``alpha_peak = tan(pi / (2 C)) / B``; beyond the peak it falls, towards ``D sin(C pi / 2)``
(> 0 for C < 2). The fall matters: linearised past the peak, the slope is negative, so the
prediction knows that steering further costs front force and steering back regains it (held
flat at ``D`` instead, the controller wound the steering up to 25 deg on the 54 km/h circle
of the planar plant and ran wide; with the fall it steered 10 deg and completed).

With ``mu = inf`` the force is ``K alpha`` (the paper's linear tyres). The model is
linearised every step at the current slip angles: :func:`axle_force` gives the force and its
slope there (the effective stiffness); the affine term of the discrete model carries the
offset ``F - slope * alpha`` (:mod:`controller.discretize`).
"""

from __future__ import annotations

import math

__all__ = ["G", "axle_force", "axle_peaks", "peak_slip"]

G = 9.81  # m/s^2, the gravity of the axle loads (also the identification's)


def axle_peaks(m: float, lf: float, lr: float, mu: float) -> tuple[float, float]:
    """Peak axle forces ``(front, rear)`` [N]: ``mu`` times the static axle loads."""
    weight = mu * m * G / (lf + lr)
    return weight * lr, weight * lf


def peak_slip(stiffness: float, peak: float, shape: float) -> float:
    """Slip angle [rad] of the peak force: ``tan(pi / (2 C)) / B``."""
    return math.tan(0.5 * math.pi / shape) * shape * peak / stiffness


def axle_force(alpha: float, stiffness: float, peak: float, shape: float) -> tuple[float, float]:
    """``(F, dF/dalpha)`` of one axle at the slip angle ``alpha`` [rad]: stiffness ``K``
    [N/rad], peak force ``D`` [N] (``inf``: linear, ``F = K alpha``) and shape factor ``C``."""
    if math.isinf(peak):
        return stiffness * alpha, stiffness
    b = stiffness / (shape * peak)
    x = b * alpha
    angle = shape * math.atan(x)
    return peak * math.sin(angle), peak * math.cos(angle) * shape * b / (1.0 + x * x)
