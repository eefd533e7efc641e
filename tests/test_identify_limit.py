"""The limit test of cosim identify (cosim/identify/limit.py): the ramp steer stops past the
peak (or at a spin's start, or where no tyre could follow) and the fit finds the friction
coefficient and the shape of a bicycle whose saturating tyres are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.tyres import G
from cosim.identify.experiments import Recording
from cosim.identify.limit import AY_CEILING, PAST_PEAK_S, RampToLimit, fit_limit
from cosim.identify.response import ModelParams
from cosim.plant import OUTPUTS

T, VX = 0.05, 20.0
CAR = ModelParams(m=1500.0, Iz=2400.0, Ccf=50000.0, Ccr=60000.0, lf=1.2, lr=1.5, tau=0.1)


def _axle(alpha: float, k: float, load: float, mu: float, shape: float) -> float:
    """The plant's tyre, written out here: D sin(C atan(B alpha)) without a clamp (it falls
    past its peak), or linear for mu = inf."""
    if math.isinf(mu):
        return k * alpha
    return mu * load * math.sin(shape * math.atan(k / (shape * mu * load) * alpha))


def _drive(mu: tuple[float, float], shape: float, steer_max: float = 0.5):
    """The ramp steer on a bicycle at 20 m/s with per-axle friction ``mu`` (front, rear) and
    the lag of CAR (RK4, 10 substeps a sample); the recording and the policy."""
    p, policy = CAR, RampToLimit(T, steer_max)
    loads = (p.m * G * p.lr / (p.lf + p.lr), p.m * G * p.lf / (p.lf + p.lr))

    def rhs(z: np.ndarray, u: float) -> tuple[np.ndarray, float]:
        vy, r, w = z
        fyf = _axle(w - (vy + p.lf * r) / VX, 2 * p.Ccf, loads[0], mu[0], shape)
        fyr = _axle((p.lr * r - vy) / VX, 2 * p.Ccr, loads[1], mu[1], shape)
        ay = (fyf + fyr) / p.m
        return np.array([ay - VX * r, (p.lf * fyf - p.lr * fyr) / p.Iz, (u - w) / p.tau]), ay

    z, rows, steering, wheel = np.zeros(3), [], [], [0.0]
    row = np.zeros(len(OUTPUTS))
    row[OUTPUTS.index("vx")] = VX
    rows.append(row.copy())
    for k in range(policy.max_samples):
        u = policy(k, rows[-1])
        if u is None:
            break
        steering.append(u)
        h = T / 10
        for _ in range(10):
            k1 = rhs(z, u)[0]
            k2 = rhs(z + h / 2 * k1, u)[0]
            k3 = rhs(z + h / 2 * k2, u)[0]
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + rhs(z + h * k3, u)[0])
        row[OUTPUTS.index("vy")], row[OUTPUTS.index("r")] = z[0], z[1]
        row[OUTPUTS.index("ay")] = rhs(z, u)[1]
        rows.append(row.copy())
        wheel.append(z[2])
    rec = Recording("ramp steer", "limit", VX, T, np.array(steering), np.array(rows),
                    np.array(wheel), frozenset(OUTPUTS), "bicycle")  # fmt: skip
    return rec, policy


@pytest.mark.parametrize(("mu", "shape"), [(0.55, 1.3), (0.9, 1.8)])
def test_the_fit_finds_the_known_tyres(mu, shape):
    rec, policy = _drive((mu, mu), shape)
    assert policy.peak_found
    ay = np.abs(rec.channel("ay"))
    k_peak = int(np.argmax(ay[: policy.ramp_end + 1]))
    assert 0 <= (policy.ramp_end - k_peak) * T <= PAST_PEAK_S + T  # at or past the peak
    assert 0.95 * mu * G < ay.max() < 1.001 * mu * G  # at its limit (a drift may end it first)
    assert rec.steering[-1] == 0.0 and abs(rec.channel("r")[-1]) < 1e-3  # back to straight
    found = fit_limit(rec, policy, CAR)
    assert found.mu == pytest.approx(mu, rel=2e-3)
    assert found.tyre_shape == pytest.approx(shape, rel=0.02)
    assert found.residual_rms < 2e-3 and found.std["mu"] < 1e-3


def test_the_lag_stands_in_for_a_wheel_angle_the_plant_does_not_show():
    rec, policy = _drive((0.7, 0.7), 1.5)
    blind = Recording(rec.name, rec.purpose, rec.speed_mps, rec.T, rec.steering, rec.outputs,
                      None, rec.measured, rec.plant)  # fmt: skip
    assert fit_limit(blind, policy, CAR).mu == pytest.approx(0.7, rel=2e-3)
    lagless = fit_limit(blind, policy, ModelParams(**{**vars(CAR), "tau": 0.0}))
    assert abs(lagless.residual_rms) > 2 * fit_limit(blind, policy, CAR).residual_rms


def test_a_linear_plant_has_no_limit_to_find():
    rec, policy = _drive((math.inf, math.inf), 1.5)
    assert not policy.peak_found
    assert np.abs(rec.channel("ay")).max() == pytest.approx(AY_CEILING, rel=0.02)
    assert math.isinf(fit_limit(rec, policy, CAR).mu)
    rec, policy = _drive((math.inf, math.inf), 1.5, steer_max=0.01)  # the steering's end
    assert not policy.peak_found and max(rec.steering) == pytest.approx(0.01)


def test_a_car_that_starts_to_spin_is_released_and_has_its_limit():
    """The rear grips less than the front: near the rear's peak the car oversteers and its
    sideslip grows faster than the turn; the ramp stops there, before a spin that the
    release could not stop, and the fitted friction is about the rear's."""
    rec, policy = _drive((0.9, 0.75), 1.5)
    vy, vx = rec.channel("vy"), rec.channel("vx")
    assert policy.peak_found and policy.recovered and np.abs(np.arctan2(vy, vx)).max() < 0.1
    assert abs(rec.channel("r")[-1]) < 1e-6  # back to straight running
    assert fit_limit(rec, policy, CAR).mu == pytest.approx(0.75, rel=0.03)
