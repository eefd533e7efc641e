"""Plan and drive race-track laps: ``cosim speed-profile`` then a closed-loop run of each lap.

For every race-track file in ``TRACKS`` (e.g. the public race-track database's ``tracks``
folder, in its own layout), every ``--lat-accel`` and every controller: the profile
``cosim speed-profile FILE --lat-accel A --accel 2 --decel 5 [--max-speed V]``, then the run
of it on the default plant (``cosim run --path LAP``), measured over its lap: completed, max
and RMS lateral error, where the worst error or the failure was, lap time, smallest margin to
the track edges, time off track, and how a lost lap ended (ran wide or spun). The
controllers: ``default`` (what ``cosim run`` uses: the model calibrated to the plant, its
saturating tyres and 30 deg steering range), with ``--linear-tyres`` the same calibrated
model with linear tyres (``mu = inf``: no saturation in the prediction, no grip cap on the
speed), and, for each ``--actuator-tau``, the paper's textbook controller with that steering
lag and ``--delta-max-deg``.

Writes ``OUT/profiles/*.csv`` (and their plots), ``OUT/results.csv`` (a row per run, appended
as each run ends: an interrupted study keeps what it measured and resumes), ``OUT/results.md``
(a row per run) and ``OUT/comparison.md`` (a row per track, a column per limit and
controller).

Usage: ``python benchmarks/run_race_tracks.py TRACKS --out OUT [--lat-accel 6 8.5 9.5]
[--linear-tyres] [--actuator-tau 0 0.1] [--delta-max-deg 30] [--max-speed 120]``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

from cosim.cli import main as cosim
from cosim.closedloop import build_scenario, run_closed_loop
from cosim.closedloop import timeseries as ts
from cosim.closedloop.track_metrics import record_track_metrics
from cosim.common.errors import CosimError

FIELDS = (
    "track", "length_m", "lat_accel", "controller", "completed", "max_abs_e_m", "rms_e_m",
    "s_worst_m", "end_s_m", "end_time_s", "reason", "lap_time_s", "profile_lap_time_s",
    "min_margin_m", "min_margin_s_m", "off_track_time_s", "max_abs_ay_mps2",
    "max_abs_delta_deg", "max_abs_sideslip_deg",
)  # fmt: skip
LINEAR = "default, linear tyres"


def plan(track: Path, lat: float, max_speed: float | None, out: Path) -> Path | None:
    """The profile of ``track`` (reused if planned before); ``None`` if it cannot be read."""
    lap = out / "profiles" / f"{track.stem}_lat{lat:g}.csv"
    if lap.exists():
        return lap
    lap.parent.mkdir(parents=True, exist_ok=True)
    args = ["speed-profile", str(track), "--lat-accel", f"{lat:g}", "--accel", "2",
            "--decel", "5", "--out", str(lap)]  # fmt: skip
    if max_speed is not None:
        args += ["--max-speed", f"{max_speed:g}"]
    return lap if cosim(args) == 0 else None


def drive(lap: Path, settings: dict) -> dict:
    """Run ``lap`` once (``settings``: scenario settings) and measure its lap."""
    scenario = build_scenario(path=str(lap), **settings)
    reference = scenario.reference()
    length = reference.path.length
    t_profile = reference.speed.travel_time(0.0, length)
    result = run_closed_loop(scenario)
    record = result.record
    s = record[:, ts.INDEX["s"]]
    e = record[:, ts.INDEX["lateral_error"]]
    k = int(np.nanargmax(np.abs(e)))
    metrics = record_track_metrics(record, reference.waypoints.widths, lap_length=length)
    finite = e[np.isfinite(e)]
    return {
        "length_m": length, "completed": result.summary.completed,
        "max_abs_e_m": float(np.max(np.abs(finite))),
        "rms_e_m": float(np.sqrt(np.mean(finite**2))), "s_worst_m": float(s[k]),
        "end_s_m": float(record[-1, ts.INDEX["s"]] - s[0]),
        "end_time_s": float(record[-1, ts.INDEX["time"]]),
        "reason": result.summary.reason,
        "lap_time_s": metrics.lap_time_s, "profile_lap_time_s": t_profile,
        "min_margin_m": metrics.min_margin_m, "min_margin_s_m": metrics.min_margin_s_m,
        "off_track_time_s": metrics.off_track_time_s,
        "max_abs_ay_mps2": float(np.nanmax(np.abs(record[:, ts.INDEX["ay"]]))),
        "max_abs_delta_deg": math.degrees(float(np.nanmax(np.abs(record[:, ts.INDEX["delta"]])))),
        "max_abs_sideslip_deg": math.degrees(float(np.nanmax(np.abs(np.arctan2(
            record[:, ts.INDEX["vy"]], record[:, ts.INDEX["vx"]]))))),
    }  # fmt: skip


def ending(r: dict) -> str:
    """How a lost lap ended, where and when: "**spun** at 27 %, 23.2 s"."""
    reason = r["reason"]
    how = next((h for h in ("spun", "ran wide") if f"({h}" in reason), reason.split(":")[0])
    where = 100 * float(r["end_s_m"]) / float(r["length_m"])
    return f"**{how}** at {where:.0f} %, {float(r['end_time_s']):.1f} s"


def comparison(rows: list[dict]) -> str:
    """A line per track, a column per (lateral limit, controller): max / RMS |e| (m) and lap
    time of a completed lap, how a lost one ended; last, each column's tally."""
    columns = sorted({(float(r["lat_accel"]), r["controller"]) for r in rows})
    cells = {(r["track"], float(r["lat_accel"]), r["controller"]): r for r in rows}
    tracks = sorted({r["track"] for r in rows})
    head = " | ".join(f"lat. {lat:g}: {name}" for lat, name in columns)
    lines = [f"| track | km | {head} |", "|---|---:|" + "---|" * len(columns)]
    for track in tracks:
        found = [cells.get((track, *c)) for c in columns]
        km = next(float(r["length_m"]) for r in found if r) / 1000
        text = []
        for r in found:
            if r is None:
                text.append("")
            elif r["completed"] in (True, "True"):
                text.append(f"{float(r['max_abs_e_m']):.3f} / {float(r['rms_e_m']):.3f}, "
                            f"{float(r['lap_time_s']):.1f} s")  # fmt: skip
            else:
                text.append(ending(r))
        lines.append(f"| {track} | {km:.2f} | " + " | ".join(text) + " |")
    tally = []
    for c in columns:
        runs = [cells[(t, *c)] for t in tracks if (t, *c) in cells]
        done = [r for r in runs if r["completed"] in (True, "True")]
        spun = sum("(spun" in r["reason"] for r in runs)
        worst = max((float(r["max_abs_e_m"]) for r in done), default=math.nan)
        tally.append(f"{len(done)}/{len(runs)} laps, max {worst:.3f} m, {spun} spun")
    lines.append("| **all** | | " + " | ".join(tally) + " |")
    return "\n".join(lines) + "\n"


def table(rows: list[dict]) -> str:
    """One markdown line per track and setting."""
    lines = [
        "| track | km | lat. limit | controller | result | max / RMS \\|e\\| (m) | lap time "
        "(s, profile) | smallest margin (m) | off track (s) |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        done = r["completed"] in (True, "True")
        length = float(r["length_m"])
        where = f"{100 * float(r['end_s_m']) / length:.0f} %, {float(r['end_time_s']):.1f} s"
        result = "lap" if done else f"**failed** at {where}: {r['reason']}"
        lap = (
            f"{float(r['lap_time_s']):.1f} ({float(r['profile_lap_time_s']):.1f})" if done else "-"
        )
        lines.append(
            f"| {r['track']} | {length / 1000:.2f} | {float(r['lat_accel']):g} | "
            f"{r['controller']} | {result} | {float(r['max_abs_e_m']):.3f} / "
            f"{float(r['rms_e_m']):.3f} | {lap} | {float(r['min_margin_m']):.2f} | "
            f"{float(r['off_track_time_s']):.1f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("tracks", type=Path, help="folder of race-track files (*.csv)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--lat-accel", type=float, nargs="+", default=[6.0])
    p.add_argument("--actuator-tau", type=float, nargs="*", default=[],
                   help="also the paper's controller with these steering lags (s)")  # fmt: skip
    p.add_argument("--delta-max-deg", type=float, default=30.0,
                   help="steering bound; the tightest hairpins need more than 10 deg")  # fmt: skip
    p.add_argument("--max-speed", type=float, help="km/h (default: speed-profile's)")
    p.add_argument("--linear-tyres", action="store_true",
                   help="also the calibrated model with linear tyres (mu = inf)")  # fmt: skip
    args = p.parse_args()
    results = args.out / "results.csv"
    rows = list(csv.DictReader(results.open())) if results.exists() else []
    done = {(r["track"], float(r["lat_accel"]), r["controller"]) for r in rows}
    paper = {"controller_model": "paper"}
    linear = {LINEAR: {"controller": {"vehicle": {"mu": math.inf}}}} if args.linear_tyres else {}
    controllers = {"default": {}, **linear, **{
        f"paper, actuator_tau {tau:g}": {**paper, "controller": {
            "actuator_tau": tau, "delta_max": math.radians(args.delta_max_deg)}}
        for tau in args.actuator_tau
    }}  # fmt: skip
    for lat in args.lat_accel:
        for track in sorted(args.tracks.glob("*.csv")):
            lap = plan(track, lat, args.max_speed, args.out)
            if lap is None:
                print(f"{track.name}: skipped (cannot be read, see above)", file=sys.stderr)
                continue
            for name, settings in controllers.items():
                if (track.stem, lat, name) in done:
                    continue
                try:
                    measured = drive(lap, settings)
                except CosimError as exc:
                    print(f"{track.stem} lat {lat:g} {name}: refused: {exc}", file=sys.stderr)
                    continue
                row = {"track": track.stem, "lat_accel": lat, "controller": name, **measured}
                new = not results.exists()
                with results.open("a", newline="") as f:
                    writer = csv.DictWriter(f, FIELDS)
                    if new:
                        writer.writeheader()
                    writer.writerow(row)
                rows.append(row)
                print(f"{track.stem} lat {lat:g} {name}: {row['reason']}, max |e| "
                      f"{row['max_abs_e_m']:.3f} m", flush=True)  # fmt: skip
    (args.out / "results.md").write_text(table(rows))
    (args.out / "comparison.md").write_text(comparison(rows))
    print(f"wrote {results}, {args.out / 'results.md'} and {args.out / 'comparison.md'}")


if __name__ == "__main__":
    main()
