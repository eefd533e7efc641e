"""Speed holding: exact discrete responses, integral action, anti-windup, modes, bad input."""

import math

import pytest

from controller import SpeedController


def test_proportional_loop_on_an_integrator_matches_the_exact_solution():
    """Plant v+ = v + T a with a = kp (v* - v): error e_k = (1 - T kp)^k e_0 exactly."""
    T, kp = 0.05, 2.0
    sc = SpeedController("acceleration", T=T, kp=kp, ki=0.0, accel_limits=(-100, 100))
    v, target = 5.0, 10.0
    for k in range(1, 60):
        v += T * sc.command(v, target)
        assert target - v == pytest.approx(5.0 * (1 - T * kp) ** k, rel=1e-12)


def test_integral_action_removes_a_constant_resistance():
    """Plant with a constant resistance (0.3 m/s^2) unknown to the controller: P alone leaves
    the offset 0.3/kp; PI reaches the target."""
    T, drag = 0.05, 0.3

    def final_speed(ki):
        sc = SpeedController("acceleration", T=T, kp=1.0, ki=ki)
        v = 10.0
        for _ in range(2000):
            v += T * (sc.command(v, 10.0) - drag)
        return v

    assert 10.0 - final_speed(0.0) == pytest.approx(drag / 1.0, rel=1e-6)
    assert final_speed(0.5) == pytest.approx(10.0, abs=1e-6)


def test_anti_windup_freezes_the_integrator_while_saturated():
    """0 -> 15 m/s with a 1 m/s^2 limit: the integrator is frozen while saturated, so the
    speed settles without the overshoot of a naive PI (which is also simulated here)."""
    T, kp, ki, target = 0.05, 1.0, 0.1, 15.0
    sc = SpeedController("acceleration", T=T, kp=kp, ki=ki, accel_limits=(-3.0, 1.0))
    v, speeds, saturated_steps = 0.0, [], 0
    naive_v, naive_i, naive_speeds = 0.0, 0.0, []
    for _ in range(int(60 / T)):
        before = sc.integral
        a = sc.command(v, target)
        if sc.saturated:  # pushing the upper limit with a positive error: integrator frozen
            saturated_steps += 1
            assert a == 1.0 and sc.integral == before
        v += T * a
        speeds.append(v)
        naive_i += (target - naive_v) * T
        naive_v += T * min(max(kp * (target - naive_v) + ki * naive_i, -3.0), 1.0)
        naive_speeds.append(naive_v)
    assert saturated_steps > 100
    assert max(speeds) < target + 0.15
    assert max(naive_speeds) > target + 1.0  # what the frozen integrator prevents
    assert speeds[-1] == pytest.approx(target, abs=1e-3)


def test_torque_mode_scales_by_mass_and_radius_and_feedforward_cancels_resistance():
    acc = SpeedController("acceleration", kp=1.0, ki=0.0)
    trq = SpeedController("torque", kp=1.0, ki=0.0, mass=1500.0, wheel_radius=0.3)
    assert trq.command(9.0, 10.0) == pytest.approx(acc.command(9.0, 10.0) * 1500.0 * 0.3)
    ff = SpeedController(
        "torque", kp=1.0, ki=0.0, mass=1500.0, wheel_radius=0.3, c_drag=0.4, c_roll=0.01
    )
    force = 0.4 * 10.0**2 + 0.01 * 1500.0 * 9.81
    assert ff.command(10.0, 10.0) == pytest.approx(force * 0.3)  # zero error: pure feed-forward


def test_speed_mode_passes_the_target_through():
    sc = SpeedController("speed", speed_limits=(0.0, 30.0))
    assert sc.command(3.0, 12.5) == 12.5
    assert sc.command(3.0, 40.0) == 30.0 and sc.saturated


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mode": "throttle"}, r"mode must be one of \('torque', 'acceleration', 'speed'\)"),
        ({"T": 0.0}, r"SpeedController T must be a finite number > 0, got 0.0$"),
        ({"kp": -1.0}, r"kp must be a finite number >= 0, got -1.0$"),
        ({"ki": math.nan}, r"ki must be a finite number >= 0, got nan$"),
        ({"accel_limits": (1.0, -1.0)}, r"accel_limits needs min < max"),
        ({"accel_limits": (1.0,)}, r"accel_limits must be a \(min, max\) pair"),
        ({"wheel_radius": 0.0}, r"wheel_radius must be a finite number > 0, got 0.0$"),
    ],
)
def test_bad_speed_controller_settings(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        SpeedController(**kwargs)


def test_non_finite_measurement_is_rejected():
    with pytest.raises(ValueError, match="must be finite"):
        SpeedController().command(math.nan, 10.0)
