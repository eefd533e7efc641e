"""How well the run's warnings (``cosim/closedloop/watch.py``) foresee a lost car.

The closed loops: the four manoeuvres at 36 and 54 km/h on both shipped plants, and the
lane change and a gentle sine path (5 m, wavelength 586 m) at 36, 60, 80, 100 and 120 km/h
on the default plant, each with the calibrated controller (``auto``) and the paper's. For a
run that ended early it reports whether a warning came first and how long before the end;
for a completed run, any warning is a false alarm. The note that the controller caps the
target speed by its tyres' grip is printed with the warnings but is no sign and not counted.

    python benchmarks/run_watch_check.py [--workers 2]

Prints one line a run and the counts: warned before failing, failed unwarned, false alarms.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.closedloop import build_scenario, run_closed_loop  # noqa: E402

PLANTS = ("fmus/vehicle.fmu", "fmus/vehicle_planar.fmu")
MANEUVERS = ("dlc", "lane_change", "circle", "iso3888_1")
SWEEP_KMH = (36.0, 60.0, 80.0, 100.0, 120.0)
MODELS = ("auto", "paper")
GRIP_CAP_NOTE = "the target speed is capped by the grip"  # watch.grip_cap_note: no sign


def sine_path(folder: Path) -> Path:
    """The gentle sine of the speed sweep: 5 m amplitude, wavelength 586 m, 2.4 km."""
    x = np.arange(0.0, 2400.0, 5.0)
    path = folder / "sine.csv"
    rows = "".join(f"{a},{5.0 * math.sin(2.0 * math.pi * a / 586.0)}\n" for a in x)
    path.write_text("X,Y\n" + rows)
    return path


def jobs(sine: Path) -> list[dict]:
    """Every run of the check, as build_scenario keywords."""
    out = [
        {"maneuver": m, "speed_kmh": v, "plant": str(ROOT / p), "controller_model": cm}
        for p in PLANTS for m in MANEUVERS for v in (36.0, 54.0) for cm in MODELS
    ]  # fmt: skip
    for v in SWEEP_KMH:
        for cm in MODELS:
            out.append({"path": str(sine), "speed_kmh": v, "controller_model": cm})
            out.append({"maneuver": "lane_change", "speed_kmh": v, "controller_model": cm})
    return out


def run_one(kwargs: dict) -> tuple[dict, bool, str, float, float, list[str]]:
    """One run: completed, reason, max |lateral error|, end time, warnings."""
    s = run_closed_loop(build_scenario(**kwargs)).summary
    return (
        kwargs,
        s.completed,
        s.reason,
        s.max_abs_lateral_error_m,
        s.simulated_time_s,
        list(s.warnings),
    )


def warned_at(warning: str) -> float:
    """The time a warning names (``at t = 3.25 s``)."""
    found = re.search(r"at t = ([0-9.]+) s", warning)
    return float(found.group(1)) if found else math.nan


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run_one, jobs(sine_path(Path(tmp)))))
    warned = unwarned = false_alarms = completed = 0
    leads = []
    for kw, done, reason, error, end, warnings in rows:
        signs = [w for w in warnings if not w.startswith(GRIP_CAP_NOTE)]
        name = kw.get("maneuver", "sine")
        plant = Path(kw.get("plant", PLANTS[0])).name
        print(f"{'completed' if done else 'ENDED    '} {name} {kw['speed_kmh']:g} km/h {plant} "
              f"{kw['controller_model']}: max |e_lat| {error:.3f} m; {reason}"
              + "".join(f"\n    warning: {w}" for w in warnings))  # fmt: skip
        if done:
            completed += 1
            false_alarms += bool(signs)
        elif signs:
            warned += 1
            leads.append(end - min(warned_at(w) for w in signs))
        else:
            unwarned += 1
    lead = f" ({min(leads):.2f}-{max(leads):.2f} s before the end)" if leads else ""
    print(f"\n{len(rows)} runs: {len(rows) - completed} ended early, {warned} of them warned "
          f"first{lead}, {unwarned} unwarned; {completed} completed, {false_alarms} of them "
          f"warned")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
