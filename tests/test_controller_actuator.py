"""Steering actuator lag and command delay: configuration, the augmented prediction model, and
closed loops against a bicycle plant (Eq. 1, solve_ivp) whose steering lags and is delayed
(coded here, independently of the controller's model). Bounds are set just above the values
measured when these tests were written (stated per test)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from controller import LTVMPC, MPCConfig, make_maneuver
from controller.actuator import discrete_model
from controller.model import bicycle_jacobians
from controller.simulate import bicycle_plant_rhs


def _lag_plant_rhs(t, z, u, p, tau):
    """Bicycle driven by the wheel angle z[6], which follows the command u with lag tau."""
    return np.append(bicycle_plant_rhs(t, z[:6], z[6], p), (u - z[6]) / tau)


def _closed_loop(cfg, speed, *, tau=0.2, delay=0, measured=False, maneuver="dlc"):
    """Max |lateral error| over the manoeuvre from X = 0, or None if it exceeds 5 m."""
    path = make_maneuver(maneuver)
    s = path.project(0.0, 0.0).s
    X, Y, phi, _ = (float(v) for v in path.sample(s))
    z = np.array([0.0, speed, phi, 0.0, Y, X, 0.0])
    mpc = LTVMPC(cfg)
    in_flight = [0.0] * delay
    worst = 0.0
    for _ in range(int(150.0 / speed / cfg.T)):
        proj = path.project(z[5], z[4], s)
        s = proj.s
        worst = max(worst, abs(proj.lateral_error))
        if worst > 5.0:
            return None
        step = mpc.step(z[:6].copy(), path, s, delta_wheel=z[6] if measured else None)
        in_flight.append(step.delta)
        u = in_flight.pop(0)
        sol = solve_ivp(_lag_plant_rhs, (0.0, cfg.T), z, args=(u, cfg.vehicle, tau), rtol=1e-8)
        z = sol.y[:, -1].copy()
    assert mpc.failures == 0
    return worst


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"actuator_tau": -0.1}, r"actuator_tau must be a finite number >= 0, got -0.1$"),
        ({"actuator_tau": math.inf}, r"actuator_tau must be a finite number >= 0, got inf$"),
        ({"actuator_tau": math.nan}, r"actuator_tau must be a finite number >= 0, got nan$"),
        ({"delay_steps": -1}, r"delay_steps must be an integer >= 0, got -1$"),
        ({"delay_steps": 1.5}, r"delay_steps must be an integer >= 0, got 1.5$"),
        ({"qp_solver": "cvxopt"}, r"qp_solver must be one of \('daqp', 'osqp'\)"),
    ],
)
def test_bad_actuator_and_delay_settings_are_rejected_by_name(kwargs, message):
    with pytest.raises((TypeError, ValueError), match=message):
        MPCConfig(**kwargs)


def test_new_settings_round_trip_through_dict():
    cfg = MPCConfig(actuator_tau=0.2, delay_steps=2, qp_solver="osqp")
    assert MPCConfig.from_dict(cfg.to_dict()) == cfg


def test_zoh_actuator_model_is_the_exponential_of_the_augmented_system():
    """ZOH of bicycle + lag equals expm of the continuous 7-state affine system assembled
    here from the bicycle Jacobians; with Euler the actuator row is the exact lag."""
    cfg = MPCConfig()
    x = np.array([0.2, 12.0, 0.1, 0.05, 1.0, 30.0])
    wheel, u0, tau, T = 0.02, 0.03, 0.2, 0.05
    f0, jx, ju = bicycle_jacobians(x, wheel, cfg.vehicle)
    m = np.zeros((9, 9))
    m[:6, :6], m[:6, 6], m[6, 6], m[6, 7] = jx, ju, -1.0 / tau, 1.0 / tau
    m[:6, 8] = f0 - jx @ x - ju * wheel
    e = expm(m * T)
    a, b, d = discrete_model(x, wheel, u0, cfg.vehicle, T, tau, "zoh")
    np.testing.assert_allclose(a, e[:7, :7], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b, e[:7, 7], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(d, e[:7, 8], rtol=1e-10, atol=1e-12)
    a, b, d = discrete_model(x, wheel, u0, cfg.vehicle, T, tau, "euler")
    pole = math.exp(-T / tau)
    assert a[6, 6] == pytest.approx(pole) and b[6] == pytest.approx(1 - pole) and d[6] == 0.0
    np.testing.assert_allclose(a[:6, 6], T * ju)  # the vehicle is driven by the wheel angle


def test_ideal_limit_of_the_actuator_model_is_the_plain_model():
    """A 0.1 ms lag gives (nearly) the controller of the ideal actuator."""
    path = make_maneuver("dlc")
    X, Y, phi, _ = (float(v) for v in path.sample(60.0))
    x = np.array([0.1, 12.0, phi + 0.02, 0.05, Y + 0.3, X])
    plain = LTVMPC(MPCConfig(discretization="zoh")).step(x, path, 60.0)
    lag = LTVMPC(MPCConfig(discretization="zoh", actuator_tau=1e-4)).step(x, path, 60.0)
    assert lag.delta == pytest.approx(plain.delta, abs=1e-6)


def test_actuator_model_tracks_a_lagging_plant_that_the_plain_model_loses():
    """Plant steering lag 0.2 s, DLC at 54 km/h: the ideal-actuator MPC diverges (measured:
    beyond 5 m after 9.5 s), the MPC with actuator_tau = 0.2 stays within 0.122 m."""
    assert _closed_loop(MPCConfig(), 15.0) is None
    assert _closed_loop(MPCConfig(actuator_tau=0.2), 15.0) < 0.14


def test_measured_wheel_angle_agrees_with_the_actuator_model():
    """Fed the plant's true wheel angle the loop equals the one run on the model's estimate
    (the model is exact here): measured 0.082 m both, lane change at 36 km/h."""
    cfg = MPCConfig(actuator_tau=0.2)
    modelled = _closed_loop(cfg, 10.0, maneuver="lane_change")
    measured = _closed_loop(cfg, 10.0, maneuver="lane_change", measured=True)
    assert measured == pytest.approx(modelled, abs=1e-4)
    assert measured < 0.1


def test_delay_compensation_keeps_a_delayed_loop_stable():
    """Three samples of command delay (0.15 s) plus the 0.2 s lag at 54 km/h: without
    compensation the loop diverges (measured after 8.1 s); with delay_steps = 3 it tracks
    within 0.127 m, close to the undelayed loop (0.122 m)."""
    assert _closed_loop(MPCConfig(actuator_tau=0.2), 15.0, delay=3) is None
    assert _closed_loop(MPCConfig(actuator_tau=0.2, delay_steps=3), 15.0, delay=3) < 0.14


def test_commands_in_flight_are_reported_and_reset():
    path = make_maneuver("dlc")
    X, Y, phi, _ = (float(v) for v in path.sample(60.0))
    mpc = LTVMPC(MPCConfig(delay_steps=2))
    x = np.array([0.0, 12.0, phi, 0.0, Y + 0.5, X])
    first = mpc.step(x, path, 60.0)
    assert first.delta != 0.0
    assert mpc.delta_wheel == 0.0  # the plant still holds the initial command
    mpc.step(x, path, 60.0)
    assert mpc.delta_wheel == first.delta  # two samples after sending, the first one acts
    mpc.reset()
    assert mpc.delta_wheel == 0.0 and mpc.delta_prev == 0.0
