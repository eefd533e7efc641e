"""The prediction model's saturating axle curves (controller/tyres.py): the Magic Formula's
closed forms, the linear limit, the model's Jacobians and its steady-state limit mu g."""

import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from controller import VehicleParams
from controller.model import bicycle_jacobians, bicycle_rhs
from controller.tyres import G, axle_force, axle_peaks, peak_slip

K, D = 117000.0, 7600.0  # N/rad, N: an axle of the default car


def _magic_formula(alpha: np.ndarray, k: float, d: float, c: float) -> np.ndarray:
    """D sin(C atan(B alpha)), B = K / (C D), written out again."""
    return d * np.sin(c * np.arctan(k / (c * d) * alpha))


@pytest.mark.parametrize("shape", [1.1, 1.3, 1.85])
def test_the_curve_is_the_magic_formula_rising_to_its_peak_and_falling_beyond(shape):
    a_peak = peak_slip(K, D, shape)
    # the peak of the formula itself, found numerically
    fine = np.linspace(0.0, 3.0 * a_peak, 300001)
    assert fine[np.argmax(_magic_formula(fine, K, D, shape))] == pytest.approx(a_peak, rel=1e-4)
    assert axle_force(a_peak, K, D, shape)[0] == pytest.approx(D, rel=1e-12)
    for alpha in np.linspace(-3.0 * a_peak, 3.0 * a_peak, 61):
        force, slope = axle_force(alpha, K, D, shape)
        assert force == pytest.approx(_magic_formula(alpha, K, D, shape), rel=1e-12, abs=1e-9)
        h = 1e-7
        fd = (_magic_formula(alpha + h, K, D, shape) - _magic_formula(alpha - h, K, D, shape)) / (
            2 * h
        )
        assert slope == pytest.approx(fd, rel=1e-6, abs=1e-3)
        if abs(abs(alpha) - a_peak) > 1e-6:  # rises to the peak, falls past it
            assert np.sign(slope) == (1 if abs(alpha) < a_peak else -1)
    assert axle_force(0.0, K, D, shape) == (0.0, pytest.approx(K, rel=1e-12))
    far = axle_force(1e6, K, D, shape)[0]  # towards D sin(C pi / 2), still pulling
    assert far == pytest.approx(D * math.sin(shape * math.pi / 2), rel=1e-3) and far > 0


def test_infinite_peak_is_the_linear_tyre_exactly():
    for alpha in (-0.3, -1e-3, 0.0, 0.02, 0.4):
        assert axle_force(alpha, K, math.inf, 1.5) == (K * alpha, K)


def test_axle_peaks_are_mu_times_the_static_loads():
    f, r = axle_peaks(1723.0, 1.468, 1.232, 0.8)
    assert f + r == pytest.approx(0.8 * 1723.0 * G, rel=1e-15)
    assert f / r == pytest.approx(1.232 / 1.468, rel=1e-15)
    assert axle_peaks(1723.0, 1.468, 1.232, math.inf) == (math.inf, math.inf)


def _linear_transcription(x: np.ndarray, d: float, p: VehicleParams):
    """Eq. 1's linear-tyre model and Jacobians, written out again term by term in the
    order the model had them before its tyres could saturate."""
    vy, vx, phi, r = x[:4]
    m, iz, ccf, ccr, lf, lr, sgn = p.m, p.Iz, p.Ccf, p.Ccr, p.lf, p.lr, p.front_force_x_sign
    inv = 1.0 / vx
    inv2 = inv * inv
    af, ar = d - (vy + lf * r) * inv, (lr * r - vy) * inv
    fyf, fyr = 2.0 * ccf * af, 2.0 * ccr * ar
    kf, kr = 2.0 * ccf, 2.0 * ccr
    c, s = math.cos(phi), math.sin(phi)
    f = [
        -vx * r + (fyf + fyr) / m,
        vy * r + (2.0 * (p.Clf * p.sf + p.Clr * p.sr) + sgn * fyf * d) / m,
        r,
        (lf * fyf - lr * fyr) / iz,
        vx * s + vy * c,
        vx * c - vy * s,
    ]
    dfv, dfx, dfr = -inv, (vy + lf * r) * inv2, -lf * inv
    drv, drx, drr = -inv, -(lr * r - vy) * inv2, lr * inv
    jx = [
        [(kf * dfv + kr * drv) / m, -r + (kf * dfx + kr * drx) / m, 0, -vx + (kf * dfr + kr * drr)
         / m, 0, 0],
        [r + sgn * kf * dfv * d / m, sgn * kf * dfx * d / m, 0, vy + sgn * kf * dfr * d / m, 0, 0],
        [0, 0, 0, 1, 0, 0],
        [(lf * kf * dfv - lr * kr * drv) / iz, (lf * kf * dfx - lr * kr * drx) / iz, 0,
         (lf * kf * dfr - lr * kr * drr) / iz, 0, 0],
        [c, s, vx * c - vy * s, 0, 0, 0],
        [-s, c, -vx * s - vy * c, 0, 0, 0],
    ]  # fmt: skip
    ju = [kf / m, sgn * kf * (af + d) / m, 0, lf * kf / iz, 0, 0]
    return np.array(f), np.array(jx, dtype=float), np.array(ju)


def test_linear_tyres_give_the_papers_model_bit_for_bit():
    """mu = inf (the default) is the model as it was: every entry equal, not only close.
    Negative control: the saturating branch's order of d(Fyf delta)/d delta, kf d + Fyf,
    differs in the last bits at some of these points."""
    rng = np.random.default_rng(5)
    reordered = 0
    for p in (VehicleParams(), VehicleParams.textbook()):
        for _ in range(50):
            x = np.array([rng.normal(0, 1), rng.uniform(1, 40), rng.normal(0, 2),
                          rng.normal(0, 0.5), rng.normal(0, 50), rng.normal(0, 50)])  # fmt: skip
            d = rng.normal(0, 0.1)
            ours = bicycle_jacobians(x, d, p)
            for a, b in zip(ours, _linear_transcription(x, d, p), strict=True):
                assert np.array_equal(a, b)
            kf, af = 2.0 * p.Ccf, d - (x[0] + p.lf * x[3]) / x[1]
            reordered += p.front_force_x_sign * (kf * d + kf * af) / p.m != ours[2][1]
    assert reordered > 0


@pytest.mark.parametrize("mu", [0.3, 0.9])
def test_saturating_jacobians_match_central_differences(mu):
    """Points on both sides of the peaks (mu 0.3: most slip angles are past them), where
    the slopes are negative."""
    p = VehicleParams(mu=mu, tyre_shape=1.7, sf=0.1)
    rng = np.random.default_rng(7)
    saturated = 0
    for _ in range(60):
        x = np.array([rng.normal(0, 0.6), rng.uniform(3, 30), rng.normal(0, 1),
                      rng.normal(0, 0.3), 0.0, 0.0])  # fmt: skip
        u = rng.normal(0, 0.05)
        f, jx, ju = bicycle_jacobians(x, u, p)
        af = u - (x[0] + p.lf * x[3]) / x[1]
        saturated += abs(af) > peak_slip(2 * p.Ccf, axle_peaks(p.m, p.lf, p.lr, mu)[0], 1.7)
        jx_fd = np.empty((6, 6))
        for i in range(6):
            e = np.zeros(6)
            e[i] = h = 1e-7 * max(1.0, abs(x[i]))
            jx_fd[:, i] = (bicycle_rhs(x + e, u, p) - bicycle_rhs(x - e, u, p)) / (2 * h)
        ju_fd = (bicycle_rhs(x, u + 1e-8, p) - bicycle_rhs(x, u - 1e-8, p)) / 2e-8
        np.testing.assert_allclose(jx, jx_fd, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(ju, ju_fd, rtol=1e-5, atol=1e-5)
    assert 5 < saturated < 60


def test_the_models_steady_state_lateral_acceleration_tops_out_at_mu_g():
    """Steady turns (vy, r constant) at 20 m/s for growing steering: ay = vx r rises to
    mu g (both axles at their peaks) and no further; with linear tyres it keeps rising."""
    vx = 20.0

    def steady_ay(p: VehicleParams, delta: float, guess: np.ndarray) -> tuple[float, np.ndarray]:
        def rows(z: np.ndarray) -> list[float]:
            f = bicycle_rhs(np.array([z[0], vx, 0.0, z[1], 0.0, 0.0]), delta, p)
            return [f[0], f[3]]

        z, _, ok, _ = fsolve(rows, guess, full_output=True, xtol=1e-13)
        return (vx * z[1] if ok == 1 else math.nan), z

    p = VehicleParams(mu=0.85, tyre_shape=1.6, lf=1.2, lr=1.5)  # understeering: a stable limit
    z, ays = np.zeros(2), []
    for delta in np.linspace(0.002, 0.2, 100):
        ay, z = steady_ay(p, float(delta), z)
        ays.append(ay)
    ays = np.array(ays)
    assert np.nanmax(ays) == pytest.approx(0.85 * G, rel=1e-3)
    assert np.all(ays[np.isfinite(ays)] <= 0.85 * G * (1 + 1e-9))
    linear, _ = steady_ay(VehicleParams(lf=1.2, lr=1.5), 0.2, np.zeros(2))
    assert linear > 2.0 * 0.85 * G


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mu", 0.0, "VehicleParams.mu must be a number > 0 (inf allowed), got 0.0"),
        ("mu", math.nan, "VehicleParams.mu must be a number > 0 (inf allowed), got nan"),
        ("tyre_shape", 2.0, "VehicleParams.tyre_shape must be a number in (1, 2), got 2.0"),
        ("tyre_shape", 1.0, "VehicleParams.tyre_shape must be a number in (1, 2), got 1.0"),
        ("tyre_shape", "1.5", "VehicleParams.tyre_shape must be a finite number, got '1.5'"),
    ],
)
def test_bad_tyre_settings_are_refused_by_name(field, value, message):
    with pytest.raises(ValueError) as info:
        VehicleParams(**{field: value})
    assert str(info.value) == message
