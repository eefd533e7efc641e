"""Closed loop on the default plant (roll, tyre lag, steering actuator and compliance, roll
steer) with the paper's controller: every run completes but the 54 km/h circle, which the car
cannot follow within its 2 m corridor."""

from __future__ import annotations

import math

import pytest

from cosim.closedloop import build_scenario, run_closed_loop

CASES = [(m, v) for m in ("dlc", "lane_change", "circle", "iso3888_1") for v in (36.0, 54.0)]


@pytest.mark.slow
@pytest.mark.parametrize(("maneuver", "speed"), [c for c in CASES if c != ("circle", 54.0)])
def test_every_maneuver_completes_on_the_default_plant(maneuver, speed):
    scenario = build_scenario(maneuver=maneuver, speed_kmh=speed, controller_model="paper")
    s = run_closed_loop(scenario).summary
    assert s.completed, s.reason
    assert s.qp_failures == 0
    # Measured max |lateral error| (m), 36 / 54 km/h: dlc 0.045 / 0.32, lane_change 0.063 /
    # 0.25, circle 0.45 / -, iso3888_1 0.075 / 0.92. The paper's model knows neither the 0.1 s
    # steering lag nor the tyres' load sensitivity nor the steering system's understeer; with
    # tau_steer = 0 the 54 km/h dlc gives 0.050 m. The bounds are the measured values with a
    # margin, to catch a plant that got worse.
    bound = 1.0 if speed == 54.0 else 0.6
    assert s.max_abs_lateral_error_m < bound


@pytest.mark.slow
@pytest.mark.parametrize("controller_model", ["paper", "auto"])
def test_the_54_kmh_circle_leaves_its_corridor(controller_model):
    """7.5 m/s2 on a 30 m radius, entered from a straight line: the car runs wide (it used
    to "complete" 2.8-3.4 m off the path). The paper's controller saturates its steering at
    its 10 deg bound; the calibrated one (30 deg bound), whose tyres saturate in its
    prediction, stops short of it (measured 12.7 deg), where more steering gives no more
    force, with the car at its tyres' limit."""
    scenario = build_scenario(maneuver="circle", speed_kmh=54.0, controller_model=controller_model)
    s = run_closed_loop(scenario).summary
    assert not s.completed and s.reason.startswith("diverged: |lateral error|")
    assert "(ran wide: " in s.reason
    if controller_model == "paper":
        assert s.max_abs_steering_rad == pytest.approx(s.steering_bound_rad)
    else:
        assert s.steering_bound_rad == pytest.approx(math.radians(30.0))
        assert s.max_abs_steering_rad < 0.5 * s.steering_bound_rad
        assert s.max_abs_lateral_accel_mps2 > 0.8 * 9.81


@pytest.mark.slow
def test_steering_lag_is_what_costs_accuracy_at_54_kmh():
    """With an ideal actuator the default plant is tracked about as well as the planar one by
    the paper's controller, which does not model the lag."""
    ideal = build_scenario(maneuver="dlc", speed_kmh=54.0, plant_parameters={"tau_steer": 0.0},
                           controller_model="paper")  # fmt: skip
    lagging = build_scenario(maneuver="dlc", speed_kmh=54.0, controller_model="paper")
    e_ideal = run_closed_loop(ideal).summary.max_abs_lateral_error_m
    e_lag = run_closed_loop(lagging).summary.max_abs_lateral_error_m
    assert e_ideal < 0.15 < 0.3 < e_lag  # measured 0.050 m and 0.32 m
