"""The handling limit: a ramp steer to the plant's peak lateral acceleration, and the fit of
the prediction model's saturating axle curves (:mod:`controller.tyres`) to it.

The test: straight running at the limit speed, then the steering ramps up at
:data:`RAMP_RATE` until the lateral acceleration has not grown for :data:`PAST_PEAK_S` (the
peak is behind: the car runs wide), or the body sideslip grows faster than :data:`SPIN_RATE`,
``(vx r - ay) / vx`` (it starts to spin), or ``|ay|`` passes :data:`AY_CEILING` (no road
tyre gives that: the plant has no limit to find); then back to straight at the
identification's steering rate and 3 s of straight running. A car that does not come back
(its sideslip passes :data:`SPUN_SIDESLIP` after the release, or its yaw rate has not
decayed by the end: it spins at its limit) is said so; its ramp is still fitted.

The fit: the model's own equations give the axle forces from what the mapping shows,
``Fyf + Fyr = m ay``, ``lf Fyf - lr Fyr = Iz dr/dt``, and the slip angles from ``vy``, ``r``,
``vx`` and the wheel angle (``delta_wheel`` where mapped, else the command through the
identified lag and delay). With the stiffnesses fixed at the linear fit's, the friction
coefficient ``mu`` and the shape factor ``C`` minimise the axle curves' error over the ramp
(each axle's error divided by its static load). Both axles share ``mu``: in a quasi-steady
turn both carry ``ay / g`` of their static load, so the first to reach its peak sets the
car's; the other's peak is not seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from controller.params import DEFAULT_TYRE_SHAPE
from controller.tyres import G, axle_force, axle_peaks
from cosim.identify.experiments import Recording
from cosim.identify.response import ModelParams
from cosim.identify.signals import RATE_MAX, SETTLE_S
from cosim.plant import OUTPUTS

__all__ = ["LimitFit", "RampToLimit", "axle_data", "fit_limit"]

RAMP_RATE = math.radians(0.5)  # rad/s: 0.5 deg/s, quasi-steady (peak within 0.2 % of 0.15 deg/s)
PAST_PEAK_S = 1.0  # s without a new peak of |ay| that end the ramp
SPIN_RATE = 0.05  # rad/s of sideslip growth that end it: a spin starting (the ramp's own
# quasi-steady growth is about 0.01 rad/s on the default plant)
AY_CEILING = 15.0  # m/s2: 1.5 g, beyond any road tyre
SETTLE_END_S = 3.0  # s of straight running after the release
SPUN_SIDESLIP = 0.3  # rad: a car past this after the release has spun
DECAYED = 0.2  # of the peak yaw rate: what is left at the end of a car that came back
SHAPE_BOUNDS = (1.01, 1.99)
_VX, _VY, _R, _AY = (OUTPUTS.index(n) for n in ("vx", "vy", "r", "ay"))


class RampToLimit:
    """The ramp steer as a :class:`~cosim.identify.experiments.SteeringPolicy` (samples of
    ``T`` s, the ramp up to ``steer_max`` rad at most). After the run, ``ramp_end`` is the
    last sample of the ramp, ``peak_found`` whether it reached the limit (passed a peak of
    ``|ay|``, or started to spin) and ``recovered`` whether the car came back to straight
    running."""

    def __init__(self, T: float, steer_max: float) -> None:
        self.T, self.steer_max = T, steer_max
        self.lead = int(round(SETTLE_S / T))
        ramp = int(math.ceil(steer_max / (RAMP_RATE * T)))
        self.max_samples = self.lead + 2 * ramp + int(round(SETTLE_END_S / T))
        self.ramp_end: int | None = None
        self.peak_found, self.recovered = False, True
        self._peak, self._peak_k, self._u, self._done_k = 0.0, self.lead, 0.0, 0
        self._r_peak = 0.0

    def __call__(self, k: int, outputs: np.ndarray) -> float | None:
        self._r_peak = max(self._r_peak, abs(float(outputs[_R])))
        if k < self.lead:
            return 0.0
        if self.ramp_end is None:
            ay = abs(float(outputs[_AY]))
            if ay > self._peak:
                self._peak, self._peak_k = ay, k
            past = (k - self._peak_k) * self.T >= PAST_PEAK_S
            vx, r = float(outputs[_VX]), float(outputs[_R])
            spins = (abs(vx * r) - ay) / vx > SPIN_RATE
            if past or spins or ay > AY_CEILING or self._u >= self.steer_max:
                self.ramp_end, self.peak_found = k - 1, past or spins
            else:
                self._u = min(self._u + RAMP_RATE * self.T, self.steer_max)
                return self._u
        if self._u > 0.0:  # the release
            self._u = max(self._u - RATE_MAX * self.T, 0.0)
            self._done_k = k
            return self._u
        spun = abs(math.atan2(float(outputs[_VY]), float(outputs[_VX]))) > SPUN_SIDESLIP
        if spun or (k - self._done_k) * self.T >= SETTLE_END_S:  # the yaw rate must decay
            self.recovered = not spun and abs(float(outputs[_R])) <= DECAYED * self._r_peak
            return None
        return 0.0


@dataclass(frozen=True)
class LimitFit:
    """The fitted limit: ``mu`` (inf when no peak was found), the shape factor, their
    standard errors, the RMS of the axle curves' error (fraction of the static axle load),
    the peak lateral acceleration of the ramp [m/s2], the test's speed [km/h] and whether
    the car came back to straight running after it."""

    mu: float
    tyre_shape: float
    std: dict[str, float]
    residual_rms: float
    peak_lateral_accel_mps2: float
    speed_kmh: float
    recovered: bool = True


def axle_data(
    rec: Recording, ramp: RampToLimit, p: ModelParams
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The slip angles [rad] and forces [N] of the front and the rear axle over the ramp of
    ``rec`` (from ``ramp.lead`` to ``ramp.ramp_end``; module docstring), with the inertia,
    lag and delay of ``p``."""
    vx, vy, r, ay = (rec.channel(n) for n in ("vx", "vy", "r", "ay"))
    wheel = rec.delta_wheel if rec.delta_wheel is not None else _model_wheel(rec, p)
    rdot = np.gradient(r, rec.T)
    span = slice(ramp.lead, ramp.ramp_end + 1)
    length = p.lf + p.lr
    forces = (
        (p.m * ay * p.lr + p.Iz * rdot)[span] / length,
        (p.m * ay * p.lf - p.Iz * rdot)[span] / length,
    )
    slips = ((wheel - (vy + p.lf * r) / vx)[span], ((p.lr * r - vy) / vx)[span])
    return slips, forces


def fit_limit(rec: Recording, ramp: RampToLimit, p: ModelParams) -> LimitFit:
    """``mu`` and the shape factor from the ramp ``rec`` (driven by ``ramp``), with the
    stiffnesses, inertia, lag and delay of the linear fit ``p``."""
    peak = float(np.max(np.abs(rec.channel("ay")[: ramp.ramp_end + 1])))
    if not ramp.peak_found:
        return LimitFit(math.inf, DEFAULT_TYRE_SHAPE, {}, 0.0, peak, rec.speed_kmh, ramp.recovered)
    slips, forces = axle_data(rec, ramp, p)
    stiffness = (2.0 * p.Ccf, 2.0 * p.Ccr)
    loads = axle_peaks(p.m, p.lf, p.lr, 1.0)

    def residuals(x: np.ndarray) -> np.ndarray:
        peaks = axle_peaks(p.m, p.lf, p.lr, x[0])
        return np.concatenate([
            (np.array([axle_force(a, k, d, x[1])[0] for a in alpha]) - f) / load
            for alpha, f, k, d, load in zip(slips, forces, stiffness, peaks, loads, strict=True)
        ])  # fmt: skip

    mu0 = peak / G
    result = least_squares(
        residuals, [mu0, 1.5], bounds=([0.5 * mu0, SHAPE_BOUNDS[0]], [2.0 * mu0, SHAPE_BOUNDS[1]])
    )
    rms = math.sqrt(float(np.mean(result.fun**2)))
    std = _std(result.jac, result.fun)
    return LimitFit(float(result.x[0]), float(result.x[1]), {"mu": std[0], "tyre_shape": std[1]},
                    rms, peak, rec.speed_kmh, ramp.recovered)  # fmt: skip


def _model_wheel(rec: Recording, p: ModelParams) -> np.ndarray:
    """The road-wheel angle the identified lag and delay make of the commands (rad, one per
    sample instant), as the controller's actuator model sees it."""
    u = np.concatenate((np.zeros(p.delay), rec.steering))[: len(rec.steering)]
    pole = math.exp(-rec.T / p.tau) if p.tau > 0 else 0.0
    return lfilter([0.0, 1.0 - pole], [1.0, -pole], np.append(u, u[-1]))


def _std(jac: np.ndarray, fun: np.ndarray) -> tuple[float, float]:
    """Standard errors ``s^2 (J'J)^-1`` of the fitted values (as :mod:`cosim.identify.fit`)."""
    dof = max(fun.size - jac.shape[1], 1)
    s2 = float(fun @ fun) / dof
    try:
        cov = s2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return math.inf, math.inf
    return math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(max(cov[1, 1], 0.0))
