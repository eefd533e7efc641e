"""Horizons scheduled by speed: bands, file checks, hysteresis and the switch without a jump."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controller import LTVMPC, MPCConfig, make_maneuver
from controller.horizon_schedule import HorizonBand, HorizonSchedule, ScheduledMPC
from controller.simulate import bicycle_plant_rhs
from cosim.cli import main
from cosim.closedloop.schedule_file import load_schedule, write_schedule
from cosim.closedloop.summary import RunSummary
from cosim.common.errors import ScenarioError


def test_tuned_speeds_give_bands_midway_with_open_outer_bands(tmp_path) -> None:
    schedule = HorizonSchedule.from_tuned([54, 36, 90, 72], [(14, 4), (10, 3), (30, 6), (20, 5)])
    edges = [(b.speed_min_kmh, b.speed_max_kmh) for b in schedule.bands]
    assert edges == [(None, 45.0), (45.0, 63.0), (63.0, 81.0), (81.0, None)]
    assert [(b.np, b.nc, b.tuned_speed_kmh) for b in schedule.bands] == [
        (10, 3, 36.0), (14, 4, 54.0), (20, 5, 72.0), (30, 6, 90.0),
    ]  # fmt: skip
    assert load_schedule(write_schedule(schedule, tmp_path / "s.toml")) == schedule
    text = (tmp_path / "s.toml").read_text()  # the file keeps its keys, in km/h
    assert "speed_max = 45.0" in text and "tuned_speed = 36.0" in text
    assert "speed_min_kmh" not in text


def test_band_choice_has_hysteresis_at_the_edges() -> None:
    schedule = HorizonSchedule.from_tuned([36, 54], [(10, 3), (14, 4)], hysteresis_kmh=1.0)
    assert schedule.select(44.9) == 0 and schedule.select(45.0) == 1
    assert schedule.select(45.9, active=0) == 0  # within 1 km/h beyond the edge: kept
    assert schedule.select(46.1, active=0) == 1
    assert schedule.select(44.1, active=1) == 1
    assert schedule.select(43.9, active=1) == 0


def test_a_speed_outside_closed_bands_uses_the_nearest_band() -> None:
    bands = (HorizonBand(40.0, 50.0, 10, 3), HorizonBand(60.0, 70.0, 20, 5))
    schedule = HorizonSchedule(bands, hysteresis_kmh=0.0)
    assert schedule.containing(30.0) is None and schedule.select(30.0) == 0
    assert schedule.select(56.0) == 1 and schedule.select(54.0) == 0  # in the gap
    assert schedule.select(99.0) == 1


BAD_FILES = {
    "unsorted": (
        "[[band]]\nspeed_min = 50.0\nnp = 10\nnc = 3\n"
        "[[band]]\nspeed_min = 20.0\nspeed_max = 40.0\nnp = 10\nnc = 3\n",
        "only the outer bands may be open-ended",
    ),
    "unsorted_closed": (
        "[[band]]\nspeed_min = 50.0\nspeed_max = 60.0\nnp = 10\nnc = 3\n"
        "[[band]]\nspeed_min = 20.0\nspeed_max = 40.0\nnp = 10\nnc = 3\n",
        "band[1] (20 to 40 km/h) starts below band[0] (50 to 60 km/h)",
    ),
    "overlap": (
        "[[band]]\nspeed_max = 50.0\nnp = 10\nnc = 3\n"
        "[[band]]\nspeed_min = 45.0\nnp = 10\nnc = 3\n",
        "band[1] (45 to inf km/h) overlaps band[0] (-inf to 50 km/h)",
    ),
    "nc_gt_np": ("[[band]]\nnp = 4\nnc = 6\n", "band[0] (-inf to inf km/h): nc = 6 > np = 4"),
    "float_np": ("[[band]]\nnp = 12.5\nnc = 3\n", "np must be an integer >= 1, got 12.5"),
    "missing_nc": ("[[band]]\nnp = 12\n", "band[0] needs nc"),
    "unknown_key": ("[[band]]\nnp = 12\nnc = 3\nspeed = 3\n", "band[0] has unknown key(s) speed"),
    "no_band": ("hysteresis_kmh = 1.0\n", "needs at least one [[band]] table"),
    "bad_hysteresis": ("hysteresis_kmh = -1\n[[band]]\nnp = 12\nnc = 3\n", "hysteresis_kmh"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_schedule_files_are_one_line_errors_naming_the_entry(tmp_path, name) -> None:
    text, expected = BAD_FILES[name]
    file = tmp_path / f"{name}.toml"
    file.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_schedule(file)
    message = str(info.value)
    assert expected in message and "\n" not in message and str(file) in message


def test_cli_run_with_a_bad_schedule_exits_2_with_one_line(tmp_path, capsys) -> None:
    file = tmp_path / "bad.toml"
    file.write_text("[[band]]\nnp = 4\nnc = 6\n")
    code = main(["run", "--horizons", str(file), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "nc = 6 > np = 4" in err and len(err.splitlines()) == 1
    code = main(["run", "--horizons", str(file), "--np", "10", "--out", str(tmp_path / "o2")])
    assert code == 2 and "exclude each other" in capsys.readouterr().err


def test_take_over_hands_over_command_in_flight_and_actuator_state() -> None:
    base = MPCConfig(actuator_tau=0.1, delay_steps=1)
    old, new = LTVMPC(base), LTVMPC(MPCConfig(np=30, nc=6, actuator_tau=0.1, delay_steps=1))
    path = make_maneuver("lane_change")
    x = np.array([0.0, 15.0, 0.0, 0.0, 0.5, 40.0])
    for _ in range(3):
        old.step(x, path)
    new.take_over(old)
    assert new.delta_prev == old.delta_prev != 0.0
    assert new.delta_wheel == old.delta_wheel and new.in_flight == old.in_flight != ()
    with pytest.raises(ValueError, match="delay_steps differ"):
        LTVMPC(MPCConfig()).take_over(old)


def _ramp_run(mpc: ScheduledMPC, t_end: float = 9.0) -> np.ndarray:
    """Steering commands of ``mpc`` on the nonlinear bicycle (solve_ivp) over a lane change
    while the forward speed ramps from 10 to 22 m/s (set each sample)."""
    path = make_maneuver("lane_change", x_center=80.0)
    p = MPCConfig().vehicle
    x = np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0])
    deltas = []
    for k in range(int(t_end / 0.05)):
        x[1] = min(10.0 + 1.5 * k * 0.05, 22.0)
        step = mpc.step(x, path)
        deltas.append(step.delta)
        x = solve_ivp(bicycle_plant_rhs, (0.0, 0.05), x, args=(step.delta, p), rtol=1e-7,
                      atol=1e-9).y[:, -1]  # fmt: skip
    return np.array(deltas)


def _schedule() -> HorizonSchedule:
    # edges at 62 and 68 km/h: the speed crosses them during the lane change (around 80 m)
    bands = (HorizonBand(None, 62.0, 8, 2), HorizonBand(62.0, 68.0, 30, 8),
             HorizonBand(68.0, None, 12, 3))  # fmt: skip
    return HorizonSchedule(bands)


def test_a_switch_keeps_the_steering_increment_within_its_bound(monkeypatch) -> None:
    config = MPCConfig()
    mpc = ScheduledMPC(config, _schedule())
    deltas = _ramp_run(mpc)
    assert [(s.band_from, s.band_to) for s in mpc.switches] == [(0, 1), (1, 2)]
    steps = [s.step for s in mpc.switches]
    jumps = [abs(deltas[k] - deltas[k - 1]) for k in steps]
    assert all(abs(deltas[k - 1]) > config.ddelta_max for k in steps)  # mid-manoeuvre
    assert max(jumps) <= config.ddelta_max + 1e-12
    assert np.max(np.abs(np.diff(deltas))) <= config.ddelta_max + 1e-12

    # negative control: a band controller starting afresh (from 0 rad) jumps at a switch
    monkeypatch.setattr(LTVMPC, "take_over", lambda self, other: None)
    cold = ScheduledMPC(config, _schedule())
    cold_deltas = _ramp_run(cold)
    cold_jumps = [abs(cold_deltas[s.step] - cold_deltas[s.step - 1]) for s in cold.switches]
    assert max(cold_jumps) > 1.5 * config.ddelta_max


@pytest.mark.slow
def test_scheduled_run_records_horizons_and_switches(vehicle_fmu, tmp_path) -> None:
    from cosim.closedloop import build_scenario, run_closed_loop, write_run

    file = write_schedule(HorizonSchedule.from_tuned([36, 54], [(20, 5), (25, 6)]),
                          tmp_path / "s.toml")  # fmt: skip
    scenario = build_scenario(
        maneuver="lane_change", plant=str(vehicle_fmu), horizons=str(file), duration=4.0,
        speed_profile={"s": [20.0, 30.0], "speed": [36.0, 60.0]},  # the car starts at s = 20 m
    )  # fmt: skip
    result = run_closed_loop(scenario)
    df, s = result.timeseries, result.summary
    controlled = df[df.delta.notna()]
    assert set(zip(controlled.np, controlled.nc, strict=True)) == {(20, 5), (25, 6)}
    (switch,) = s.horizon_switches
    assert switch.from_horizons == (20, 5) and switch.to_horizons == (25, 6)
    assert switch.speed_kmh >= 46.0
    assert np.max(np.abs(np.diff(controlled.delta))) <= s.steering_increment_bound_rad + 1e-12
    out = write_run(result, tmp_path / "run").folder
    assert (out / "schedule.png").is_file()
    saved = json.loads((out / "summary.json").read_text())
    assert saved["scenario"]["horizons"] == str(file) and saved["horizon_switches"][0]["from"] == [
        20,
        5,
    ]
    assert RunSummary.from_dict(saved) == s
    assert math.isclose(s.steering_increment_bound_rad, 0.0148)


def test_cli_tune_schedule_checks_its_file_before_tuning(tmp_path, capsys) -> None:
    target = tmp_path / "missing" / "s.toml"
    code = main(["tune", "--schedule", str(target), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and f"--schedule {target}: expected a file in an existing folder" in err
