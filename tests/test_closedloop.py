"""Closed loop on the plant FMU: completion, accuracy bounds, saturation, outputs, bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pandas as pd
import pytest
from conftest import PLANAR_FMU, ROOT

from cosim.closedloop import RunInterrupted, build_scenario, load_scenario, run_closed_loop
from cosim.closedloop.outputs import write_run
from cosim.common.errors import MappingError, ScenarioError
from cosim.plant import MappedPlant

DATA = ROOT / "tests" / "data"


def test_dlc_36_kmh_textbook_defaults_tracks_closely():
    # Measured: max |lateral error| 0.045 m, RMS 0.014 m (Np 20, Nc 5, the paper's model).
    result = run_closed_loop(
        build_scenario(maneuver="dlc", speed_kmh=36.0, controller_model="paper")
    )
    s = result.summary
    assert s.completed and s.reason == "reached the end of the path"
    assert s.np == 20 and s.nc == 5 and s.qp_failures == 0
    assert s.max_abs_lateral_error_m < 0.06
    assert s.rms_lateral_error_m < 0.025
    assert s.steering_saturated_steps == 0
    df = result.timeseries
    assert df.X.iloc[-1] > 159.0  # drove the whole path
    assert abs(df.vx.iloc[-1] - 10.0) < 0.1  # speed held


def test_dlc_54_kmh_completes():
    # Measured: max |lateral error| 0.079 m on the planar plant, whose tyres and lack of lag
    # match the controller's model; the default plant is checked in test_plant_closedloop.py.
    scenario = build_scenario(maneuver="dlc", speed_kmh=54.0, plant=str(PLANAR_FMU))
    s = run_closed_loop(scenario).summary
    assert s.completed and s.max_abs_lateral_error_m < 0.15


def test_paper_steering_bound_at_54_kmh_saturates_without_crashing():
    # The 54 km/h double lane change needs about 4 deg of steering; 2.5 deg cannot track it.
    s = run_closed_loop(build_scenario(maneuver="dlc", speed_kmh=54.0, paper_bounds=True)).summary
    assert s.completed
    assert s.steering_bound_rad == pytest.approx(math.radians(2.5))
    assert s.max_abs_steering_rad <= math.radians(2.5) + 1e-9
    assert s.steering_saturated_steps > 10
    assert s.max_abs_lateral_error_m > 0.2  # it cannot follow the path


@pytest.mark.parametrize("maneuver", ["dlc", "lane_change", "circle", "iso3888_1"])
@pytest.mark.parametrize("speed", [36.0, 54.0])
def test_every_maneuver_completes_at_both_speeds(maneuver, speed):
    # Bounds measured on the planar plant; the default plant: test_plant_closedloop.py.
    scenario = build_scenario(maneuver=maneuver, speed_kmh=speed, plant=str(PLANAR_FMU))
    s = run_closed_loop(scenario).summary
    assert s.completed, s.reason
    assert s.qp_failures == 0
    # the circle (R = 30 m) starts from a straight line: ay jumps to v^2/R at once
    assert s.max_abs_lateral_error_m < (1.6 if maneuver == "circle" else 0.25)


def test_circle_steady_state_lateral_acceleration_is_v2_over_r():
    result = run_closed_loop(build_scenario(maneuver="circle", speed_kmh=36.0))
    late = result.timeseries.iloc[-60:]
    assert late.ay.mean() == pytest.approx(10.0**2 / 30.0, rel=0.03)
    assert late.lateral_error.abs().max() < 0.05


def test_diverging_run_stops_early_and_keeps_its_data(tmp_path):
    result = run_closed_loop(build_scenario(maneuver="dlc", speed_kmh=36.0, np=5, nc=1))
    s = result.summary
    assert not s.completed and s.reason.startswith("diverged")
    assert s.simulated_time_s < 15.0
    write_run(result, tmp_path, plots=False)  # plots: see test_outputs_name_units_...
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["completed"] is False and saved["reason"] == s.reason
    assert len(pd.read_csv(tmp_path / "timeseries.csv")) == len(result.timeseries)


def test_interrupted_run_returns_what_it_computed(monkeypatch):
    original = MappedPlant.step
    calls = {"n": 0}

    def step(self, dt):
        calls["n"] += 1
        if calls["n"] == 40:
            raise KeyboardInterrupt
        original(self, dt)

    monkeypatch.setattr(MappedPlant, "step", step)
    with pytest.raises(RunInterrupted) as stop:
        run_closed_loop(build_scenario(maneuver="dlc", speed_kmh=36.0))
    result = stop.value.result
    assert result.summary.reason == "interrupted" and not result.summary.completed
    assert len(result.timeseries) == 40


def test_timeseries_and_summary_contents(tmp_path):
    result = run_closed_loop(build_scenario(maneuver="lane_change", speed_kmh=36.0, np=12, nc=5))
    write_run(result, tmp_path)
    df = pd.read_csv(tmp_path / "timeseries.csv")
    for column in (
        "time",
        "X",
        "Y",
        "psi",
        "vx",
        "vy",
        "r",
        "ay",
        "delta",
        "X_ref",
        "Y_ref",
        "psi_ref",
        "lateral_error",
        "yaw_error",
        "solve_time_ms",
        "qp_status",
    ):
        assert column in df.columns
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in (
        "maneuver",
        "speed_kmh",
        "np",
        "nc",
        "completed",
        "max_abs_lateral_error_m",
        "rms_lateral_error_m",
        "max_abs_yaw_error_rad",
        "max_abs_lateral_accel_mps2",
        "max_abs_steering_rad",
        "qp_failures",
        "controller_step_median_ms",
        "wall_time_s",
        "real_time_factor",
    ):
        assert key in summary, key
    assert summary["np"] == 12 and summary["nc"] == 5
    for png in ("path", "lateral_error", "steering", "lateral_accel", "overview"):
        assert (tmp_path / f"{png}.png").stat().st_size > 10_000
    # lateral error is the signed cross-track distance: check one sample independently
    row = df.iloc[len(df) // 2]
    dx, dy = row.X - row.X_ref, row.Y - row.Y_ref
    assert row.lateral_error == pytest.approx(
        -dx * math.sin(row.psi_ref) + dy * math.cos(row.psi_ref), abs=2e-3
    )


def test_third_party_plant_closed_loop_through_mapping(third_party_fmu):
    scenario = build_scenario(
        plant=str(third_party_fmu),
        mapping=str(DATA / "third_party.mapping.toml"),
        maneuver="lane_change",
        speed_kmh=36.0,
    )
    s = run_closed_loop(scenario).summary
    assert s.completed and s.max_abs_lateral_error_m < 0.3


def test_scenario_file_and_flag_overrides(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        'maneuver = "lane_change"\nspeed = 54\n[controller]\nnp = 14\nnc = 4\n'
        "[plant_parameters]\nmu = 0.9\n"
    )
    scenario = load_scenario(path, np=10)
    assert scenario.maneuver == "lane_change" and scenario.speed_kmh == 54
    assert scenario.mpc_config().np == 10 and scenario.mpc_config().nc == 4
    assert scenario.plant_parameters == {"mu": 0.9}


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"np": 3, "nc": 5}, "nc must be <= np, got nc=5 > np=3"),
        ({"np": 0, "nc": 1}, "np must be an integer >= 1, got 0"),
        ({"maneuver": "slalom"}, "unknown maneuver 'slalom'"),
        ({"speed_kmh": 0.0}, "speed (km/h) must be a finite number > 0, got 0.0"),
        ({"speed_kmh": -10.0}, "speed (km/h) must be a finite number > 0"),
    ],
)
def test_bad_settings_give_clear_errors(overrides, message):
    with pytest.raises(ScenarioError) as exc:
        build_scenario(**overrides)
    assert message in str(exc.value)


def test_malformed_scenario_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("maneuver = \n")
    with pytest.raises(ScenarioError, match="malformed TOML"):
        load_scenario(path)
    path.write_text('manuever = "dlc"\n')
    with pytest.raises(ScenarioError, match="unknown key"):
        load_scenario(path)


def test_mapping_without_steering_input(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('[inputs]\nlongitudinal = "torque"\n[outputs]\nX="X"\nY="Y"\npsi="psi"\n')
    with pytest.raises(MappingError, match="lacks 'steering'"):
        run_closed_loop(build_scenario(mapping=str(path)))


@pytest.mark.slow
def test_cli_run_writes_outputs_and_reports_errors(tmp_path):
    out = tmp_path / "dlc36"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "cosim.cli",
            "run",
            "--plant",
            str(ROOT / "fmus/vehicle.fmu"),
            "--maneuver",
            "dlc",
            "--speed",
            "36",
            "--np",
            "12",
            "--nc",
            "3",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert "completed" in run.stdout
    assert {p.name for p in out.iterdir()} >= {"timeseries.csv", "summary.json", "path.png"}
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "cosim.cli",
            "run",
            "--np",
            "3",
            "--nc",
            "5",
            "--out",
            str(tmp_path / "x"),
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2
    assert bad.stderr.strip() == "error: controller: MPCConfig.nc must be <= np, got nc=5 > np=3"


def test_spin_out_ends_as_diverged_not_as_an_exception():
    s = run_closed_loop(
        build_scenario(maneuver="dlc", speed_kmh=72.0, plant_parameters={"mu": 0.4})
    ).summary
    assert not s.completed
    assert s.reason.startswith("diverged")
    assert 0.0 < s.progress < 1.0


def test_non_finite_plant_output_keeps_the_good_rows(monkeypatch):
    original = MappedPlant.read
    calls = {"n": 0}

    def read(self):
        calls["n"] += 1
        y = original(self)
        return y * float("nan") if calls["n"] > 100 else y

    monkeypatch.setattr(MappedPlant, "read", read)
    result = run_closed_loop(build_scenario(maneuver="dlc", speed_kmh=36.0))
    s = result.summary
    assert not s.completed and "not finite" in s.reason
    assert len(result.timeseries) == 100
    assert s.simulated_time_s == pytest.approx(99 * 0.05)
    assert s.progress > 0.2


def test_cli_out_path_that_is_a_file(tmp_path):
    target = tmp_path / "afile"
    target.write_text("x")
    run = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", "--out", str(target)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert run.stderr.strip() == f"error: --out {target} exists and is not a folder"


def test_outputs_name_units_the_failure_and_the_steering_bound(tmp_path):
    from matplotlib.figure import Figure

    from cosim.closedloop.plots import _draw, _frames, run_title

    result = run_closed_loop(
        build_scenario(maneuver="dlc", speed_kmh=36.0, np=5, nc=1, paper_bounds=True)
    )
    assert not result.summary.completed
    assert run_title(result.summary).endswith("- NOT completed (diverged)")
    write_run(result, tmp_path)
    names = {p.name for p in tmp_path.iterdir()}
    assert {"yaw_error.png", "speed.png", "steering.png", "overview.png"} <= names
    units = pd.read_csv(tmp_path / "timeseries_units.csv", keep_default_na=False)
    unit = dict(zip(units.column, units.unit, strict=True))
    assert list(units.column) == list(pd.read_csv(tmp_path / "timeseries.csv").columns)
    assert unit["longitudinal"] == "N m"  # the built-in plant takes a wheel torque
    assert unit["delta"] == "rad" and unit["lateral_error"] == "m" and unit["time"] == "s"
    frames, marks = _frames([("MPC", result)])
    assert frames[0][0] == "MPC - NOT completed (diverged)"
    assert marks["steering_bound_deg"] == pytest.approx(2.5)
    ax = Figure().add_subplot()
    _draw(ax, "steering", frames, marks)
    levels = {round(line.get_ydata()[0], 9) for line in ax.get_lines()[1:]}
    assert levels == {2.5, -2.5}  # the bound lines, in degrees as the steering trace
    assert max(abs(ax.get_lines()[0].get_ydata())) == pytest.approx(2.5, abs=1e-6)
    write_run(result, tmp_path, plots=False)  # again without plots: no stale figure stays
    assert not list(tmp_path.glob("*.png"))


def test_the_scenario_file_example_of_the_docs_runs(tmp_path):
    # The TOML block under "## Scenario files" in docs/closedloop.md, run as written.
    text = (ROOT / "docs" / "closedloop.md").read_text()
    block = text.split("## Scenario files", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "fmus").symlink_to(ROOT / "fmus")  # the example's plant path is relative
    (tmp_path / "run.toml").write_text(block)
    scenario = load_scenario(tmp_path / "run.toml")
    assert scenario.maneuver == "circle" and scenario.maneuver_params == {"radius": 40.0}
    s = run_closed_loop(scenario).summary
    assert s.completed, s.reason
    assert s.max_abs_lateral_error_m < 0.5
