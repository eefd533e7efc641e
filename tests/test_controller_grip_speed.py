"""The target speed capped by the grip of the model's tyres (controller/grip_speed.py), against
closed forms: on an arc sqrt(f mu g R), braking before it at the loop's limit, untouched
where the profile is within the grip or the tyres are linear."""

import math

import numpy as np
import pytest

from controller import ReferencePath, VehicleParams, make_maneuver
from controller.grip_speed import GRIP_FRACTION, NODE_SPACING, grip_limited
from controller.reference import load_path_file
from controller.speed_profile import SpeedProfile
from controller.tyres import G
from cosim.closedloop.path_files import EXAMPLES_DIR

LIMITS = (-6.0, 3.0)  # the speed loop's acceleration limits (m/s2)
VEHICLE = VehicleParams(mu=0.8, tyre_shape=1.7)


def _straight_arc_straight(radius: float, before: float = 300.0) -> ReferencePath:
    """A straight, a quarter circle of ``radius`` to the left, a straight; points 0.1 m apart
    with exact heading and curvature."""
    s = np.arange(0.0, before + 0.5 * math.pi * radius + 200.0, 0.1)
    arc = np.clip(s - before, 0.0, 0.5 * math.pi * radius)
    heading = arc / radius
    x = np.where(s < before, s, before + radius * np.sin(heading))
    y = np.where(s < before, 0.0, radius * (1.0 - np.cos(heading)))
    after = s > before + 0.5 * math.pi * radius
    x[after] = before + radius
    y[after] = radius + (s[after] - before - 0.5 * math.pi * radius)
    curvature = np.where((s >= before) & ~after, 1.0 / radius, 0.0)
    return ReferencePath(x, y, heading=heading, curvature=curvature)


def test_a_corner_taken_too_fast_is_driven_at_the_grip_and_braked_for():
    radius, v0 = 60.0, 30.0
    path = _straight_arc_straight(radius)
    capped = grip_limited(SpeedProfile.constant(v0), path, VEHICLE, LIMITS)
    a_grip = GRIP_FRACTION * 0.8 * G
    v_arc = math.sqrt(a_grip * radius)
    on_arc = np.linspace(305.0, 300.0 + 0.5 * math.pi * radius - 5.0, 50)
    assert max(abs(capped(s) - v_arc) for s in on_arc) < 1e-9 * v_arc
    # on the straight before it the car brakes at the loop's 6 m/s2 (< f mu g): v^2 linear
    for d in (10.0, 20.0, 30.0):  # from the node before the arc, at most 2 m before it
        braked = [math.sqrt(v_arc**2 + 12.0 * (d - back)) for back in (NODE_SPACING, 0.0)]
        assert braked[0] <= capped(300.0 - d) <= braked[1] * (1 + 1e-12)
    assert capped(0.0) == v0 and capped(1000.0) == v0  # far before, and after it (3 m/s2 out)
    # each segment's mean acceleration (the planner's, and the feed-forward's) within limits
    accel = np.diff(capped.speed**2) / (2 * np.diff(capped.s))
    assert accel.min() >= -6.0 * (1 + 1e-9) and accel.max() <= 3.0 * (1 + 1e-9)
    assert accel.min() < -5.9 and accel.max() > 2.9


def test_a_circle_at_constant_speed_is_capped_all_round():
    path = make_maneuver("circle", radius=30.0)
    capped = grip_limited(SpeedProfile.constant(20.0), path, VEHICLE, LIMITS)
    v_grip = math.sqrt(GRIP_FRACTION * 0.8 * G * 30.0)
    values = [capped(s) for s in np.linspace(0.0, 3 * path.length, 400)]
    assert max(values) == pytest.approx(v_grip, rel=2e-3) and min(values) > 0.99 * v_grip


def test_a_profile_within_the_grip_and_linear_tyres_are_left_as_they_are():
    lap = load_path_file(str(EXAMPLES_DIR / "circuit.csv"), 0.0, 2.7, math.radians(10))
    profile = lap.speed_profile()  # about 2.5 m/s2 in the bends, up to 4.1 m/s2 along
    assert grip_limited(profile, lap.path, VehicleParams(mu=0.9), LIMITS) is profile
    assert grip_limited(profile, lap.path, VehicleParams(), LIMITS) is profile  # mu = inf
    assert grip_limited(profile, lap.path, VehicleParams(mu=0.2), None) is profile  # no loop
    capped = grip_limited(profile, lap.path, VehicleParams(mu=0.2), LIMITS)  # 1.9 m/s2
    s = np.linspace(0.0, lap.path.length, 5000)
    ratio = np.array([capped(x) / profile(x) for x in s])
    assert ratio.max() <= 1.0 + 1e-12 and ratio.min() < 0.95
    assert capped.period == profile.period == lap.path.length
