"""The 3-DOF dynamic bicycle model of the paper (Eq. 1) and its analytic Jacobians.

State ``x = [ydot, xdot, phi, phidot, Y, X]`` (body lateral and longitudinal velocity, yaw, yaw
rate, global position), input ``u = delta`` (front wheel angle, rad). Slip angles
``alpha_f = delta - (ydot + lf phidot) / xdot`` and ``alpha_r = (lr phidot - ydot) / xdot``;
front/rear axle lateral forces ``Fyf = 2 Ccf alpha_f``, ``Fyr = 2 Ccr alpha_r`` (linear tyres,
the paper's), or with a finite ``VehicleParams.mu`` the saturating curves of
:mod:`controller.tyres` (``Fyf = F_f(alpha_f)``, ``Fyr = F_r(alpha_r)``):

    m ydotdot  = -m xdot phidot + Fyf + Fyr
    m xdotdot  =  m ydot phidot + 2 (Clf sf + Clr sr) + sign * Fyf * delta
    Iz phidotdot = lf Fyf - lr Fyr
    Ydot = xdot sin(phi) + ydot cos(phi)
    Xdot = xdot cos(phi) - ydot sin(phi)

Eq. 1 as printed multiplies the front yaw-moment term by an extra ``delta``; the paper's own
Jacobians (A row 4, B entry 4) are those of the equation without it, which is also the physical
one, so it is left out here. ``sign`` is ``VehicleParams.front_force_x_sign`` (see there).
The Jacobians are exact: with saturating tyres the axle stiffnesses in them are the curves'
slopes at the current slip angles (the effective stiffnesses).
"""

from __future__ import annotations

import math

import numpy as np

from controller.params import VehicleParams
from controller.tyres import axle_force, axle_peaks

__all__ = ["N_STATES", "STATE_NAMES", "bicycle_rhs", "bicycle_jacobians"]

N_STATES = 6
STATE_NAMES = ("ydot", "xdot", "phi", "phidot", "Y", "X")


def bicycle_rhs(x: np.ndarray, delta: float, p: VehicleParams) -> np.ndarray:
    """Time derivative ``F(x, delta)`` of the state (Eq. 1/2)."""
    return bicycle_jacobians(x, delta, p)[0]


def bicycle_jacobians(
    x: np.ndarray, delta: float, p: VehicleParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(F, dF/dx, dF/ddelta)`` at ``(x, delta)``: shapes (6,), (6, 6), (6,).

    Written with scalar arithmetic because numpy overhead dominates for a 6-state model; the
    entries match the paper's A_{k,t} and B_{k,t} (Eq. 8, 11) up to the sign choice of the
    ``Fyf * delta`` term in the xdot equation.
    """
    vy, vx, phi, r = float(x[0]), float(x[1]), float(x[2]), float(x[3])
    d = float(delta)
    m, iz, ccf, ccr, lf, lr = p.m, p.Iz, p.Ccf, p.Ccr, p.lf, p.lr
    sgn = p.front_force_x_sign

    inv_vx = 1.0 / vx
    inv_vx2 = inv_vx * inv_vx
    af = d - (vy + lf * r) * inv_vx
    ar = (lr * r - vy) * inv_vx
    peak_f, peak_r = axle_peaks(m, lf, lr, p.mu)
    fyf, k_f = axle_force(af, 2.0 * ccf, peak_f, p.tyre_shape)
    fyr, k_r = axle_force(ar, 2.0 * ccr, peak_r, p.tyre_shape)
    fx_long = 2.0 * (p.Clf * p.sf + p.Clr * p.sr)
    c, s = math.cos(phi), math.sin(phi)

    f = np.array(
        [
            -vx * r + (fyf + fyr) / m,
            vy * r + (fx_long + sgn * fyf * d) / m,
            r,
            (lf * fyf - lr * fyr) / iz,
            vx * s + vy * c,
            vx * c - vy * s,
        ]
    )

    # partial derivatives of the slip angles
    daf_dvy, daf_dvx, daf_dr = -inv_vx, (vy + lf * r) * inv_vx2, -lf * inv_vx
    dar_dvy, dar_dvx, dar_dr = -inv_vx, -(lr * r - vy) * inv_vx2, lr * inv_vx
    # d(Fyf delta)/d delta: k_f (af + d) with linear tyres, in the order the paper's model had
    dfd = k_f * (af + d) if math.isinf(p.mu) else k_f * d + fyf

    jx = np.array(
        [
            [
                (k_f * daf_dvy + k_r * dar_dvy) / m,
                -r + (k_f * daf_dvx + k_r * dar_dvx) / m,
                0.0,
                -vx + (k_f * daf_dr + k_r * dar_dr) / m,
                0.0,
                0.0,
            ],
            [
                r + sgn * k_f * daf_dvy * d / m,
                sgn * k_f * daf_dvx * d / m,
                0.0,
                vy + sgn * k_f * daf_dr * d / m,
                0.0,
                0.0,
            ],
            [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
            [
                (lf * k_f * daf_dvy - lr * k_r * dar_dvy) / iz,
                (lf * k_f * daf_dvx - lr * k_r * dar_dvx) / iz,
                0.0,
                (lf * k_f * daf_dr - lr * k_r * dar_dr) / iz,
                0.0,
                0.0,
            ],
            [c, s, vx * c - vy * s, 0.0, 0.0, 0.0],
            [-s, c, -vx * s - vy * c, 0.0, 0.0, 0.0],
        ]
    )
    ju = np.array(
        [
            k_f / m,
            sgn * dfd / m,
            0.0,
            lf * k_f / iz,
            0.0,
            0.0,
        ]
    )
    return f, jx, ju
