"""A verdict that can be trusted: "completed" means the car followed the path; settings that
cannot be meant are refused before the run; signs of losing the car are reported in time."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import PLANAR_FMU

from cosim.cli import main
from cosim.closedloop import build_scenario, run_closed_loop
from cosim.closedloop.verdict import SPUN_REAR_SLIP, Verdict, lateral_message
from cosim.closedloop.watch import Watch
from cosim.common.errors import ScenarioError


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--speed", "300"], "speed 300 km/h is outside 5-250 km/h"),
        (["run", "--speed", "1e6"], "speed 1e+06 km/h is outside 5-250 km/h"),
        (["run", "--speed", "0.5"], "speed 0.5 km/h is outside 5-250 km/h"),
        (["grid", "--speed", "1e6", "--np-range", "8", "9", "--nc-range", "1", "1"],
         "speed 1e+06 km/h is outside"),
        (["run", "--steering-delay-steps", "1000"],
         "steering_delay_steps = 1000 samples (50 s) is not shorter than the run"),
        (["run", "--delay-steps", "1000"], "controller delay_steps = 1000 samples"),
        (["run", "--np", "1000"], "MPCConfig.np must be an integer <= 200"),
    ],
)  # fmt: skip
def test_settings_that_cannot_be_meant_are_refused_before_the_run(tmp_path, capsys, argv, message):
    """They used to end as "completed": --speed 300 with a 58 deg yaw error, --speed 1e6
    after one step, --steering-delay-steps 1000 with the steering never arriving."""
    out = tmp_path / "out"
    assert main([*argv, "--plant", str(PLANAR_FMU), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_speed_profile_outside_the_driven_speeds_is_refused():
    scenario = build_scenario(
        plant=str(PLANAR_FMU), speed_profile={"s": [0, 50], "speed": [40, 400]}
    )
    with pytest.raises(ScenarioError, match="speed profile's highest speed 400 km/h is outside"):
        run_closed_loop(scenario)


def test_leaving_the_yaw_corridor_fails_the_run():
    verdict = Verdict(max_yaw_error=0.5)
    assert verdict.yaw(1.0, 0.49, (0.0, 0.0)) is None
    failed = lateral_message(1.0, 2.1, 2.0, (0.0, 0.0))
    assert failed.startswith("diverged: |lateral error| 2.10 m > 2 m")
    assert verdict.yaw(1.0, -0.6, (0.0, 0.0)).startswith("diverged: |yaw error| 34.4 deg > 28.6")


def test_the_verdict_says_whether_the_car_ran_wide_or_spun():
    """By the rear slip angle: a slow hairpin's large kinematic sideslip (lr / R) with the
    rear tyres gripping runs wide; a rear past 0.2 rad has let go."""
    verdict = Verdict(max_yaw_error=0.5)
    assert lateral_message(1.0, 2.1, 2.0, (-0.05, 0.07)).endswith(
        "at t = 1.00 s (ran wide: sideslip 2.9 deg, rear slip 4.0 deg)"
    )
    assert verdict.yaw(1.0, 0.6, (0.45, -0.47)).endswith(
        "(spun: sideslip 25.8 deg, rear slip 26.9 deg)"
    )
    hairpin = lateral_message(1.0, 2.1, 2.0, (0.25, 0.1))  # lr / R = 1.232 / 5 m
    assert hairpin.endswith("(ran wide: sideslip 14.3 deg, rear slip 5.7 deg)")
    assert "(ran wide" in lateral_message(1.0, 2.1, 2.0, (0.0, SPUN_REAR_SLIP))


@pytest.mark.parametrize(
    ("settings", "how"),
    [
        ({"maneuver": "circle", "speed_kmh": 54.0}, "ran wide"),  # measured 3.1 deg
        ({"maneuver": "lane_change", "speed_kmh": 100.0,
          "controller": {"vehicle": {"mu": math.inf}}}, "spun"),  # measured 20.9 deg
    ],
)  # fmt: skip
def test_a_car_that_runs_wide_and_one_that_spins_are_told_apart(settings, how):
    """The 54 km/h circle from a straight: the steering cannot turn the car in before it
    leaves the corridor. The 100 km/h lane change (1.8 g) with the linear-tyre model: the
    car slides, then spins."""
    s = run_closed_loop(build_scenario(**settings)).summary
    assert not s.completed and s.reason.startswith("diverged") and f"({how}: " in s.reason
    rear = float(s.reason.split("rear slip ")[1].split(" deg)")[0])
    assert (rear > math.degrees(SPUN_REAR_SLIP)) == (how == "spun")


def test_a_target_above_the_grip_is_capped_and_said_so():
    """The default (calibrated) controller on the 100 km/h lane change: its tyres give
    0.88 g, it slows to 0.9 of that at the lane change's sharpest bend, sqrt(0.9 mu g /
    kappa), brakes for it beforehand and completes."""
    scenario = build_scenario(maneuver="lane_change", speed_kmh=100.0)
    mu = scenario.mpc_config().vehicle.mu
    path = scenario.reference().path
    kappa = np.abs(path.sample(np.arange(0.0, path.length, 0.1))[3]).max()
    s = run_closed_loop(scenario).summary
    assert s.completed and s.max_abs_lateral_error_m < 0.3
    (note,) = [w for w in s.warnings if w.startswith("the target speed is capped by the grip")]
    lowest = float(note.split("down to ")[1].split(" km/h")[0])
    assert lowest == pytest.approx(3.6 * math.sqrt(0.9 * mu * 9.81 / kappa), abs=0.2)
    assert "where the profile asks 100.0 km/h" in note


def test_a_speed_far_from_its_target_for_5_s_fails_the_run():
    """A car that cannot accelerate (0.02 m/s2 at most) behind a profile from 36 to 72 km/h."""
    scenario = build_scenario(
        plant=str(PLANAR_FMU), maneuver="lane_change",
        speed_profile={"s": [0.0, 40.0], "speed": [36.0, 72.0]},
        speed_control={"accel_limits": (-6.0, 0.02)},
    )  # fmt: skip
    s = run_closed_loop(scenario).summary
    assert not s.completed
    assert s.reason.startswith("failed: speed ") and "below the target" in s.reason
    assert "for 5 s" in s.reason


def test_steering_that_never_reaches_the_wheel_fails_the_run():
    """A 20 s steering lag: the road-wheel angle (delta_wheel, mapped) stays far below the
    command, and the verdict says so instead of blaming the tracking."""
    scenario = build_scenario(maneuver="dlc", plant_parameters={"tau_steer": 20.0})
    s = run_closed_loop(scenario).summary
    assert not s.completed
    assert s.reason.startswith("failed: the road-wheel angle stayed below 25% of the steering")


def test_the_old_divergence_stop_is_now_the_corridor():
    """The 54 km/h circle on the default plant used to "complete" 3.4 m off the path."""
    s = run_closed_loop(build_scenario(maneuver="circle", speed_kmh=54.0)).summary
    assert not s.completed and s.reason.startswith("diverged: |lateral error|")
    assert s.max_abs_lateral_error_m == pytest.approx(2.0, abs=0.3)


def _feed(
    watch: Watch, lateral: np.ndarray, dt: float = 0.05, saturated=None, delta=None,
    sideslip=None,
) -> list[str]:  # fmt: skip
    n = lateral.size
    saturated = np.zeros(n, bool) if saturated is None else saturated
    delta = np.zeros(n) if delta is None else delta
    sideslip = np.zeros(n) if sideslip is None else sideslip
    return [w for k in range(n) for w in watch.update(
        k * dt, float(lateral[k]), float(delta[k]), float(sideslip[k]), bool(saturated[k])
    )]  # fmt: skip


def test_a_growing_oscillation_is_noticed_and_a_damped_one_is_not():
    t = np.arange(0.0, 20.0, 0.05)
    growing = 0.01 * np.exp(0.25 * t) * np.sin(2 * math.pi * 0.6 * t)  # x1.23 a half-wave
    damped = 0.3 * np.exp(-0.15 * t) * np.sin(2 * math.pi * 0.6 * t)
    (warning,) = _feed(Watch(0.17, 0.05), growing)
    assert warning.startswith("tracking oscillates with growing amplitude at t = ")
    assert "cosim identify" in warning
    assert _feed(Watch(0.17, 0.05), damped) == []
    drift = 0.5 * np.sin(2 * math.pi * 0.05 * t) * np.exp(0.1 * t)  # 10 s half-waves: a drift
    assert _feed(Watch(0.17, 0.05), drift) == []


def test_an_error_that_jumps_at_a_bend_is_not_an_oscillation():
    """Half-wave peaks 7, 13, 18, 22 mm, then 93 mm at the next bend (the calibrated
    controller's 54 km/h double lane change): growing, but the last step is 4.2 times the one
    before, which no mode does in one half-wave; with 50 mm instead (x2.3) it is warned, and
    so is a swing whose first step only is a jump."""
    t = np.arange(0.0, 6.0, 0.05)
    half = np.abs(np.sin(2 * math.pi * 0.5 * t))  # 1 s half-waves
    sign = np.where(np.sin(2 * math.pi * 0.5 * t) >= 0, 1.0, -1.0)

    def peaks(values):
        return sign * half * np.repeat(values, 20)[: t.size]

    jump = peaks([0.007, 0.013, 0.018, 0.022, 0.093, 0.01])
    assert _feed(Watch(0.17, 0.05), jump) == []
    (warning,) = _feed(Watch(0.17, 0.05), peaks([0.007, 0.013, 0.018, 0.022, 0.050, 0.01]))
    assert "cross-track peaks 0.007 -> 0.013 -> 0.018 -> 0.022 -> 0.050 m" in warning
    # a mode's first swing out of the noise may jump (the calibrated controller at Np 12,
    # Nc 5 on the 54 km/h lane change: 0.017 -> 0.075 -> 0.127 -> 0.251 -> 0.373 m)
    (warning,) = _feed(Watch(0.17, 0.05), peaks([0.017, 0.075, 0.127, 0.251, 0.373, 0.01]))
    assert "cross-track peaks 0.017 -> 0.075 -> 0.127 -> 0.251 -> 0.373 m" in warning


def test_a_steering_swing_that_jumps_at_a_corner_is_not_an_oscillation():
    """Swings of a few thousandths of a degree on a straight, then 0.08 deg where a corner
    begins (the raceway lap at 18.3 s): no warning; growing by 1.5 a half-wave: warned."""
    t = np.arange(0.0, 3.0, 0.05)
    half = np.sin(2 * math.pi * 1.0 * t)  # 0.5 s half-waves
    sign = np.where(half >= 0, 1.0, -1.0)

    def swings(values_deg):
        return 0.05 + sign * np.abs(half) * np.radians(np.repeat(values_deg, 10)[: t.size])

    jump = swings([0.001, 0.002, 0.003, 0.004, 0.08, 0.01])
    assert _feed(Watch(0.5, 0.05), np.zeros_like(t), delta=jump) == []
    growing = swings([0.02, 0.03, 0.045, 0.07, 0.1, 0.01])
    (warning,) = _feed(Watch(0.5, 0.05), np.zeros_like(t), delta=growing)
    assert warning.startswith("the steering oscillates with growing amplitude")


def test_a_growing_steering_swing_and_sliding_are_noticed():
    t = np.arange(0.0, 20.0, 0.05)
    swing = 0.002 * np.exp(0.3 * t) * np.sin(2 * math.pi * 0.8 * t)  # x1.2 a half-wave
    (warning,) = _feed(Watch(0.17, 0.05), np.zeros_like(t), delta=0.05 + swing)
    assert warning.startswith("the steering oscillates with growing amplitude at t = ")
    steady = 0.05 + 0.01 * np.sin(2 * math.pi * 0.8 * t)  # a swing that does not grow
    assert _feed(Watch(0.17, 0.05), np.zeros_like(t), delta=steady) == []
    (warning,) = _feed(Watch(0.17, 0.05), np.zeros_like(t), sideslip=np.where(t > 3, 0.12, 0))
    assert warning.startswith("the car slides at t = 3.05 s (sideslip 6.9 deg)")


def test_signs_that_show_at_the_same_sample_are_all_reported():
    """Saturation held for 1.5 s and a slide that starts at that very sample: both."""
    t = np.arange(0.0, 3.0, 0.05)
    saturated, sideslip = t >= 0.5, np.where(t >= 1.999, 0.2, 0.0)
    warnings = _feed(Watch(0.17, 0.05), np.zeros_like(t), saturated=saturated, sideslip=sideslip)
    assert [w.split(" ")[0:3] for w in warnings] == [
        ["the", "car", "slides"],
        ["steering", "at", "its"],
    ]


def test_long_saturation_is_noticed_once():
    t = np.arange(0.0, 5.0, 0.05)
    saturated = (t > 1.0) & (t < 4.0)
    (warning,) = _feed(Watch(math.radians(10.0), 0.05), np.zeros_like(t), saturated=saturated)
    assert warning.startswith("steering at its bound (10.0 deg) for 1.5 s from t = 1.05 s")
    assert _feed(Watch(0.17, 0.05), np.zeros_like(t), saturated=t < 1.0) == []


def test_the_paper_loop_warns_of_its_growing_oscillation_long_before_it_diverges(tmp_path):
    """80 km/h on a gentle sine (5 m, min radius 1740 m): the paper's controller, which does
    not model the 0.1 s steering lag, starts to oscillate and leaves the corridor later."""
    x = np.arange(0.0, 2400.0, 5.0)
    path = tmp_path / "sine.csv"
    path.write_text("X,Y\n" + "".join(f"{a},{5 * math.sin(2 * math.pi * a / 586)}\n" for a in x))
    scenario = build_scenario(path=str(path), speed_kmh=80.0, controller_model="paper")
    s = run_closed_loop(scenario).summary
    assert not s.completed and s.reason.startswith("diverged")
    warning, *later = s.warnings
    assert "oscillates with growing amplitude" in warning and "cosim identify" in warning
    slides = [w for w in later if w.startswith("the car slides")]
    assert all("the oscillation reported before has grown into it" in w for w in slides)
    warned_at = float(warning.split("at t = ")[1].split(" s")[0])
    failed_at = float(s.reason.split("at t = ")[1].split(" s")[0])
    assert warned_at < failed_at - 5.0
