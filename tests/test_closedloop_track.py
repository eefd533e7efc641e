"""A run on a track: the lap time, the margins to the edges and the time off track in the
summary, the track's edges in the verdict, and the run read along its path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.closedloop import build_scenario, run_closed_loop, write_run


@pytest.fixture(scope="module")
def raceway():
    return run_closed_loop(build_scenario(path="raceway_lap"))


def test_a_lap_on_the_shipped_raceway_reports_its_lap_time_and_margins(raceway):
    s = raceway.summary
    assert s.completed and s.reason == "completed one lap"
    reference = raceway.scenario.reference()
    profile_time = reference.speed.travel_time(reference.start_s, reference.path.length)
    assert s.lap_time_s == pytest.approx(profile_time, abs=1.0)  # the speed follows the plan
    assert s.on_track and s.off_track_time_s == 0.0 and s.off_track_distance_m == 0.0
    # the smallest margin, checked against the widths and the recorded errors directly
    df = raceway.timeseries
    left, right = reference.waypoints.widths(df.s.to_numpy())
    margins = np.minimum(left - df.lateral_error, right + df.lateral_error)
    assert s.min_edge_margin_m == pytest.approx(float(np.nanmin(margins)))
    assert 0.0 < s.min_edge_margin_m < 6.0 and s.min_edge_margin_side in ("left", "right")


def test_leaving_a_narrow_track_fails_the_run(tmp_path):
    """Widths of 1 cm: the sharp lane change (a 3 m sigmoid scale, 0.23 m of error measured;
    at 6 m the calibrated controller keeps within 5 mm) takes the CG beyond an edge, which
    ends the run."""
    x = np.arange(0.0, 300.0, 2.0)
    y = 3.5 / (1.0 + np.exp(-(x - 100.0) / 3.0))
    file = tmp_path / "narrow.csv"
    rows = "".join(f"{a},{b},0.01,0.01\n" for a, b in zip(x, y, strict=True))
    file.write_text("X,Y,width_left,width_right\n" + rows)
    s = run_closed_loop(build_scenario(path=str(file), speed_kmh=54.0)).summary
    assert not s.completed and s.reason.startswith("left the track: the CG was beyond an edge ")
    assert s.min_edge_margin_m < 0.0 and not s.on_track
    # the run went on meanwhile: the time and distance beyond the edges are measured, more
    # than one sample's (a run that stopped at the edge could not measure them)
    assert s.off_track_time_s > 2 * s.T_s and s.off_track_distance_m > 1.0
    assert f"for {s.off_track_time_s:.2f} s over {s.off_track_distance_m:.1f} m" in s.reason


@pytest.mark.slow
def test_the_run_is_plotted_along_its_path_with_the_file_name_in_the_title(raceway, tmp_path):
    written = write_run(raceway, tmp_path)
    assert {"along_path.png", "worst_stretch.png"} <= set(written.files)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["lap_time_s"] == raceway.summary.lap_time_s
    assert "min_edge_margin_m" in summary and "off_track_time_s" in summary
    from cosim.closedloop.plots import run_title

    assert run_title(raceway.summary).startswith("raceway_lap.csv at ")
    plain = run_closed_loop(build_scenario(maneuver="dlc", duration=2.0)).summary
    assert "min_edge_margin_m" not in plain.to_dict() and plain.lap_time_s is None
