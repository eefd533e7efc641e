"""The typed run summary (JSON round trip, metrics) and the time-series schema."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controller.model import STATE_NAMES
from cosim.closedloop import build_scenario, run_closed_loop, write_run
from cosim.closedloop import timeseries as ts
from cosim.closedloop.summary import RunSummary


@pytest.fixture(scope="module")
def run():
    return run_closed_loop(build_scenario(maneuver="lane_change", speed_kmh=36.0, np=12, nc=5))


def test_summary_json_keeps_the_keys_and_reads_back(run, tmp_path):
    write_run(run, tmp_path, plots=False)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["scenario"]["maneuver"] == "lane_change"
    assert list(saved)[:4] == ["maneuver", "speed_kmh", "np", "nc"]
    for key in ("max_abs_lateral_error_m", "progress", "completed", "reason", "qp_inaccurate"):
        assert saved[key] == getattr(run.summary, key)
    assert not ({"horizons", "horizon_switches"} & set(saved))  # only in a scheduled run
    assert RunSummary.from_dict(saved) == run.summary


def test_summary_metrics_agree_with_the_table(run):
    s, df = run.summary, run.timeseries
    assert s.completed and s.steps == df.delta.notna().sum() == len(df) - 1
    assert s.max_abs_lateral_error_m == pytest.approx(df.lateral_error.abs().max(), rel=1e-15)
    assert s.rms_lateral_error_m == pytest.approx(math.sqrt((df.lateral_error**2).mean()))
    assert s.mean_abs_yaw_error_rad == pytest.approx(df.yaw_error.abs().mean())
    assert s.max_abs_steering_rad == pytest.approx(df.delta.abs().max())
    assert s.simulated_time_s == pytest.approx(df.time.iloc[-1])
    assert s.controller_step_median_ms == pytest.approx(df.step_time_ms.median())


def test_schema_indices_follow_the_column_names():
    assert ts.NAMES[ts.PLANT] == ("X", "Y", "psi", "vx", "vy", "r", "ay")
    assert ts.NAMES[ts.TRACKING] == ("s", "X_ref", "Y_ref", "psi_ref", "lateral_error",
                                     "yaw_error")  # fmt: skip
    assert ts.NAMES[ts.HORIZONS] == ("np", "nc") and ts.NAMES[ts.COMMANDS][0] == "delta"
    assert len(set(ts.NAMES)) == len(ts.NAMES)
    with pytest.raises(ValueError, match="comes before"):
        ts.span("nc", "np")


def test_controller_state_is_taken_from_the_plant_outputs_by_name():
    y = np.array([10.0, 20.0, 0.3, 15.0, -0.5, 0.1, 2.0])  # X, Y, psi, vx, vy, r, ay
    state = y[ts.STATE_FROM_OUTPUTS]
    assert STATE_NAMES == ("ydot", "xdot", "phi", "phidot", "Y", "X")
    np.testing.assert_array_equal(state, [-0.5, 15.0, 0.3, 0.1, 20.0, 10.0])


def test_units_name_every_column_and_the_longitudinal_kind():
    units = ts.units("torque")
    assert set(units) == {*ts.NAMES, "qp_status"}
    assert units["longitudinal"][0] == "N m" and units["lateral_error"][0] == "m"
    assert ts.units(None)["longitudinal"][1].startswith("not mapped")
