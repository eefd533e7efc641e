"""Which saturating axle curve fits a plant's tyres: the ramp steer of ``cosim identify``'s
limit test, and candidate curves fitted to each axle's force against its slip angle.

The ramp (controller.tyres' conventions, cosim/identify/limit.py) gives per axle the force
``Fy(alpha)`` the prediction model would need; each curve keeps the identified cornering
stiffness ``K`` (its slope at zero slip) and fits its peak ``mu Fz`` (and its shape, where it
has one), first for each axle alone, then shared by both axles as the model has it:

* Fiala (brush model, parabolic pressure): ``K z - K^2 |z| z / (3 D) + K^3 z^3 / (27 D^2)``,
  ``z = tan alpha``, ``D`` beyond ``atan(3 D / K)``;
* tanh: ``D tanh(K alpha / D)``;
* simplified Magic Formula: ``D sin(C atan(B alpha))``, ``B = K / (C D)`` (the model's).

Prints the RMS and the largest error of each fit (fraction of the axle's static load).

    python benchmarks/tyre_curves.py [--plant fmus/vehicle.fmu] [--mapping M]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from controller.tyres import axle_peaks  # noqa: E402
from cosim.identify import identify_plant  # noqa: E402
from cosim.identify.limit import axle_data  # noqa: E402
from cosim.identify.response import ModelParams  # noqa: E402
from cosim.identify.signals import SETTLE_S  # noqa: E402


def fiala(alpha: np.ndarray, k: float, d: float) -> np.ndarray:
    z, slide = np.tan(alpha), math.atan(3.0 * d / k)
    brush = k * z - k * k / (3 * d) * np.abs(z) * z + k**3 / (27 * d * d) * z**3
    return np.where(np.abs(alpha) >= slide, np.sign(alpha) * d, brush)


def magic(alpha: np.ndarray, k: float, d: float, c: float) -> np.ndarray:
    return d * np.sin(c * np.arctan(k / (c * d) * alpha))


CURVES = {  # name: (force of (alpha, K, D, shape), first shape, shape bounds or None)
    "Fiala": (lambda a, k, d, c: fiala(a, k, d), None, None),
    "tanh": (lambda a, k, d, c: d * np.tanh(k * a / d), None, None),
    "Magic Formula": (magic, 1.5, (1.01, 1.99)),
}


def fit(curve: str, data: list[tuple[np.ndarray, np.ndarray, float, float]]):
    """One (mu, shape) over the axles in ``data`` (slips, forces, stiffness, load); returns
    the values and the RMS and largest error per axle (fraction of its load)."""
    force, shape0, bounds = CURVES[curve]
    x0, lo, hi = [0.9], [0.05], [3.0]
    if shape0 is not None:
        x0, lo, hi = [0.9, shape0], [0.05, bounds[0]], [3.0, bounds[1]]

    def errors(x: np.ndarray) -> list[np.ndarray]:
        c = x[1] if shape0 is not None else None
        return [(force(a, k, x[0] * load, c) - f) / load for a, f, k, load in data]

    found = least_squares(lambda x: np.concatenate(errors(x)), x0, bounds=(lo, hi))
    return found.x, [(float(np.sqrt(np.mean(e**2))), float(np.abs(e).max()))
                     for e in errors(found.x)]  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", default=str(ROOT / "fmus" / "vehicle.fmu"))
    parser.add_argument("--mapping")
    args = parser.parse_args()
    tests = []
    model = identify_plant(args.plant, args.mapping, on_test=tests.append)
    v, rec = model.vehicle, tests[-1]  # the last test: the ramp steer to the limit
    p = ModelParams(v.m, v.Iz, v.Ccf, v.Ccr, v.lf, v.lr, model.actuator_tau, model.delay_steps)
    ramp = SimpleNamespace(lead=int(round(SETTLE_S / rec.T)),
                           ramp_end=int(np.argmax(rec.steering)))  # its ramp up  # fmt: skip
    slips, forces = axle_data(rec, ramp, p)
    loads = axle_peaks(v.m, v.lf, v.lr, 1.0)
    axles = [(a, f, 2.0 * k, load) for a, f, k, load in zip(slips, forces, (v.Ccf, v.Ccr), loads,
                                                             strict=True)]  # fmt: skip
    print(
        f"{Path(args.plant).name}: ramp steer at {rec.speed_kmh:g} km/h, peak ay "
        f"{np.abs(rec.channel('ay')).max():.3f} m/s2; Ccf {v.Ccf:.0f}, Ccr {v.Ccr:.0f} N/rad"
    )
    print("| curve | fitted to | mu | shape | front: RMS / max error | rear: RMS / max error |")
    print("|---|---|---:|---:|---:|---:|")
    for curve in CURVES:
        fits = [("front alone", [axles[0]]), ("rear alone", [axles[1]]), ("both", axles)]
        for label, data in fits:
            x, err = fit(curve, data)
            front = err[0] if label != "rear alone" else None
            rear = err[-1] if label != "front alone" else None
            cells = [f"{e[0]:.4f} / {e[1]:.4f}" if e else "" for e in (front, rear)]
            shape = f"{x[1]:.3f}" if len(x) > 1 else ""
            print(f"| {curve} | {label} | {x[0]:.4f} | {shape} | {cells[0]} | {cells[1]} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
