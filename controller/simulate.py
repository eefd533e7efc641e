"""Closed-loop reference simulation: the MPC steering a nonlinear 3-DOF bicycle plant.

This is the controller's own sanity reference while no plant FMU is involved: the plant is
Eq. 1 with linear tyres and the forward speed held constant (ideal speed control), coded here
independently of :mod:`controller.model` and integrated with ``scipy.integrate.solve_ivp``
(RK45, tight tolerances) over each sample with the steering held (zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from controller.mpc import LTVMPC
from controller.params import VehicleParams
from controller.paths import ReferencePath
from controller.validation import check_real

__all__ = ["bicycle_plant_rhs", "simulate_bicycle"]


def bicycle_plant_rhs(t: float, x: np.ndarray, delta: float, p: VehicleParams) -> np.ndarray:
    """Eq. 1 plant with constant forward speed: state ``[ydot, xdot, phi, phidot, Y, X]``."""
    vy, vx, phi, r = x[0], x[1], x[2], x[3]
    fyf = 2.0 * p.Ccf * (delta - math.atan2(vy + p.lf * r, vx))
    fyr = 2.0 * p.Ccr * (-math.atan2(vy - p.lr * r, vx))
    return np.array(
        [
            (fyf + fyr) / p.m - vx * r,
            0.0,
            r,
            (p.lf * fyf - p.lr * fyr) / p.Iz,
            vx * math.sin(phi) + vy * math.cos(phi),
            vx * math.cos(phi) - vy * math.sin(phi),
        ]
    )


def simulate_bicycle(
    mpc: LTVMPC,
    path: ReferencePath,
    speed_mps: float,
    duration: float,
    *,
    x0: np.ndarray | None = None,
    plant: VehicleParams | None = None,
) -> pd.DataFrame:
    """Run the MPC against the nonlinear bicycle plant at constant ``speed_mps`` [m/s].

    The plant's slip angles use ``atan`` (the prediction model uses their small-angle form),
    so plant and model differ slightly even with equal parameters. Starts at ``x0`` (default:
    on the path start point, aligned with it). Returns one row per control step with time,
    state, steering, errors w.r.t. the path (projection of the CG) and solver information.
    """
    check_real("speed_mps (m/s)", speed_mps, positive=True)
    check_real("duration (s)", duration, positive=True)
    p = plant or mpc.config.vehicle
    T = mpc.config.T
    if x0 is None:
        X0, Y0, phi0, _ = path.sample(0.0)
        x = np.array([0.0, speed_mps, float(phi0), 0.0, float(Y0), float(X0)])
    else:
        x = np.array(x0, dtype=float)
        x[1] = speed_mps
    mpc.reset()
    s = None
    rows = []
    for k in range(int(round(duration / T))):
        proj = path.project(x[5], x[4], s, yaw=x[2])
        s = proj.s
        step = mpc.step(x, path, s)
        rows.append(
            {
                "t": k * T,
                **dict(zip(("ydot", "xdot", "phi", "phidot", "Y", "X"), x, strict=True)),
                "s": s,
                "e_lat": proj.lateral_error,
                "e_phi": proj.heading_error,
                "delta": step.delta,
                "status": step.status,
                "solved": step.solved,
                "slack": step.slack,
                "saturated": step.saturated,
                "iterations": step.iterations,
                "step_time_s": step.step_time_s,
            }
        )
        sol = solve_ivp(bicycle_plant_rhs, (0.0, T), x, args=(step.delta, p), rtol=1e-8, atol=1e-10)
        x = sol.y[:, -1].copy()
    return pd.DataFrame(rows)
