"""Drive the shipped waypoint paths and a speed step; print one Markdown table row per run.

Usage: ``python benchmarks/run_paths.py`` (from the repository root, textbook defaults).
"""

from __future__ import annotations

import numpy as np

from cosim.closedloop import build_scenario, run_closed_loop

RUNS = {
    "iso3888_1.csv at 36 km/h": {"path": "iso3888_1", "speed_kmh": 36.0},
    "iso3888_1 built-in at 36 km/h": {"maneuver": "iso3888_1", "speed_kmh": 36.0},
    "iso3888_1.csv at 54 km/h": {"path": "iso3888_1", "speed_kmh": 54.0},
    "circuit.csv, its speed column": {"path": "circuit"},
    "lane_change, 36 -> 54 km/h step at s = 60 m": {
        "maneuver": "lane_change",
        "speed_profile": {"s": [0.0, 60.0, 60.1, 200.0], "speed": [36.0, 36.0, 54.0, 54.0]},
    },
}


def main() -> None:
    print(
        "| run | completed | distance (m) | max \\|e_lat\\| (m) | RMS e_lat (m) | "
        "mean \\|vx - v_target\\| (m/s) | max \\|vx - v_target\\| (m/s) | wall (s) |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for label, settings in RUNS.items():
        result = run_closed_loop(build_scenario(**settings))
        s, df = result.summary, result.timeseries.dropna(subset=["v_target"])
        err = np.abs(df.vx - df.v_target)
        covered = result.timeseries.s.iloc[-1] - result.timeseries.s.iloc[0]
        print(
            f"| {label} | {s.completed} | {covered:.1f} | {s.max_abs_lateral_error_m:.4f} "
            f"| {s.rms_lateral_error_m:.4f} | {err.mean():.3f} | {err.max():.3f} "
            f"| {s.wall_time_s:.2f} |"
        )


if __name__ == "__main__":
    main()
