"""The speed sweep: the paper's controller and the calibrated one from 36 to 120 km/h.

Three manoeuvres at 36, 60, 80, 100 and 120 km/h on the default plant, textbook settings
(Np 20, Nc 5, T 0.05 s, |delta| <= 10 deg), with the paper's uncalibrated model, with the
model shipped for the plant (``controller_model = "auto"``: saturating tyres, the speed
capped by their grip) and with that model's linear tyres (``mu = inf``):

* ``lane_change``: the built-in 3.5 m lane change over 30 m (its demand grows with v^2:
  beyond 0.5 mu g from about 50 km/h, beyond the tyres above 60 km/h);
* ``lane_change, 0.3 g``: the same 3.5 m lane change lengthened with speed so that the
  reference asks for 0.3 g at its peak (30 m at 36 km/h, 93 m at 120 km/h);
* ``gentle sine``: a 5 m sine path, wavelength 586 m (smallest radius 1740 m), two periods:
  the path the divergence was first seen on.

    python benchmarks/run_speed_sweep.py [--plant P] [--workers 2] [--out folder]

Prints a markdown table (max |lateral error| in m, or how and where the run stopped: spun or
ran wide; a completed run whose target the grip capped gives its lowest target) and, with
``--out``, writes ``speed_sweep.csv``. The target: calibrated <= 0.3 m wherever the
reference stays within 0.5 mu g.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.closedloop import build_scenario, run_closed_loop  # noqa: E402
from cosim.closedloop import timeseries as ts  # noqa: E402
from cosim.identify.model_choice import resolve_controller_model  # noqa: E402

SPEEDS_KMH = (36.0, 60.0, 80.0, 100.0, 120.0)
TARGET_M, TARGET_SHARE = 0.3, 0.5  # max |e_lat| where the reference is within 0.5 mu g
SINE_AMPLITUDE_M, SINE_RADIUS_M = 5.0, 1740.0
LANE_CHANGE_PEAK = 0.385  # max of sech^2(z) tanh(z): the tanh profile's peak curvature factor


def sine_path(folder: Path) -> Path:
    """The gentle sine: Y = A sin(2 pi X / L), L from the smallest radius A (2 pi / L)^2 = 1/R."""
    wavelength = 2 * math.pi * math.sqrt(SINE_AMPLITUDE_M * SINE_RADIUS_M)
    x = np.arange(0.0, 2 * wavelength + 1.0, 2.0)
    y = SINE_AMPLITUDE_M * np.sin(2 * math.pi * x / wavelength)
    path = folder / "gentle_sine.csv"
    np.savetxt(path, np.c_[x, y], delimiter=",", header="X,Y", comments="", fmt="%.6f")
    return path


def scaled_lane_change(speed_kmh: float, g_share: float = 0.3, offset: float = 3.5) -> dict:
    """``lane_change`` parameters whose reference peaks at ``g_share`` g (30 m at least)."""
    v = speed_kmh / 3.6
    length = max(30.0, v * math.sqrt(LANE_CHANGE_PEAK * offset * 16.0 / (g_share * 9.81)))
    return {"length": length, "x_center": 30.0 + length, "x_end": 120.0 + 2.0 * length}


def cases(sine: Path) -> list[tuple[str, dict]]:
    out = []
    for speed in SPEEDS_KMH:
        out.append(("lane_change", {"maneuver": "lane_change", "speed_kmh": speed}))
        longer = {"maneuver_params": scaled_lane_change(speed)}
        out.append(
            ("lane_change, 0.3 g", {"maneuver": "lane_change", "speed_kmh": speed, **longer})
        )
        out.append(("gentle sine", {"path": str(sine), "speed_kmh": speed}))
    return out


def peak_demand(settings: dict) -> float:
    """Largest lateral acceleration the reference asks for at the run's speed (m/s2)."""
    reference = build_scenario(**settings).reference()
    s = np.arange(0.0, reference.path.length, 0.1)
    kappa = reference.path.sample(s)[3]
    return float(np.max(np.abs(kappa))) * (settings["speed_kmh"] / 3.6) ** 2


CONTROLLERS = {
    "paper": ("paper", {}),
    "calibrated, linear tyres": ("auto", {"controller": {"vehicle": {"mu": math.inf}}}),
    "calibrated": ("auto", {}),
}


def one(job: tuple[str, str, dict]) -> dict:
    name, controller, settings = job
    model, extra = CONTROLLERS[controller]
    scenario = build_scenario(**settings, **extra, controller_model=model)
    started = time.perf_counter()
    result = run_closed_loop(scenario)
    s, v_target = result.summary, result.record[:, ts.INDEX["v_target"]]
    return {
        "manoeuvre": name, "speed_kmh": settings["speed_kmh"], "controller": controller,
        "completed": s.completed, "reason": s.reason, "max_abs_lateral_error_m":
        s.max_abs_lateral_error_m, "saturated_steps": s.steering_saturated_steps,
        "lowest_target_kmh": 3.6 * float(np.nanmin(v_target)),
        "wall_s": time.perf_counter() - started,
    }  # fmt: skip


def cell(row: dict) -> str:
    """max |e_lat| (m) of a completed run (and its lowest target where the grip capped it);
    how and when an unfinished one stopped."""
    if row["completed"]:
        capped = row["lowest_target_kmh"] < row["speed_kmh"] - 0.5
        return f"{row['max_abs_lateral_error_m']:.3f}" + (
            f" (target down to {row['lowest_target_kmh']:.0f} km/h)" if capped else ""
        )
    reason = row["reason"]
    what = next((h for h in ("spun", "ran wide") if f"({h}" in reason), None)
    what = what or ("spun" if "spun" in reason else reason.split(":")[0])
    when = reason.split("at t = ", 1)[-1].split(" ")[0] if "at t = " in reason else ""
    return f"**{what}** at {when} s" if when else f"**{what}**"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", default=str(ROOT / "fmus" / "vehicle.fmu"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", help="folder for speed_sweep.csv")
    args = parser.parse_args()
    model = resolve_controller_model("auto", args.plant)
    if model is None:
        sys.exit(f"no shipped controller model for {args.plant}: run cosim identify first")
    with tempfile.TemporaryDirectory() as folder:
        sine = sine_path(Path(folder))
        runs = [(n, {**s, "plant": args.plant}) for n, s in cases(sine)]
        jobs = [(n, c, s) for n, s in runs for c in CONTROLLERS]
        started = time.perf_counter()
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(one, jobs))
        demands = {(n, s["speed_kmh"]): peak_demand(s) for n, s in runs}
    wall = time.perf_counter() - started
    mu_g = 9.81  # the default plant: mu = 1
    print("| manoeuvre | km/h | reference peak ay (g) | " + " | ".join(CONTROLLERS) + " | target |")
    print("|---|---:|---:|" + "---:|" * len(CONTROLLERS) + "---|")
    by_key = {(r["manoeuvre"], r["speed_kmh"], r["controller"]): r for r in rows}
    failures = 0
    for name, settings in runs:
        speed = settings["speed_kmh"]
        share = demands[(name, speed)] / mu_g
        calibrated = by_key[(name, speed, "calibrated")]
        if share <= TARGET_SHARE:
            met = calibrated["completed"] and calibrated["max_abs_lateral_error_m"] <= TARGET_M
            failures += not met
            target = "met" if met else "**missed**"
        else:
            target = "beyond 0.5 mu g"
        cells = " | ".join(cell(by_key[(name, speed, c)]) for c in CONTROLLERS)
        print(f"| {name} | {speed:g} | {share:.2f} | {cells} | {target} |")
    print(f"\n{len(rows)} runs in {wall:.1f} s with {args.workers} workers")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with (out / "speed_sweep.csv").open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
