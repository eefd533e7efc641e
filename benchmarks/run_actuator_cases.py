"""Steering lag and delay on the vehicle FMU: the table of docs/controller.md.

The plant's actuator lag is ``tau_steer = 0.2`` s; for the double lane change and the lane
change at 36 and 54 km/h the paper's controller runs with its ideal actuator model, with
``actuator_tau = 0.2`` set by hand, and with a real one-sample steering delay in the master,
compensated (``delay_steps = 1``) or not; and the calibrated controller: the model ``cosim
identify`` fits to this very plant (with ``tau_steer = 0.2``), without and with the real delay
(the identification saw no delay, so it is compensated by setting ``delay_steps = 1``).

    python benchmarks/run_actuator_cases.py [--plant fmus/vehicle.fmu] [--tau-steer 0.2]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import pandas as pd

from cosim.closedloop import build_scenario, run_closed_loop
from cosim.identify import identify_plant

PAPER = "paper"
CASES = (  # name, controller model, [controller] settings, the master's steering delay
    ("paper: ideal actuator model", PAPER, {}, 0),
    ("paper + actuator_tau 0.2", PAPER, {"actuator_tau": 0.2}, 0),
    ("paper + actuator_tau 0.2, 1-sample delay, delay_steps 1", PAPER,
     {"actuator_tau": 0.2, "delay_steps": 1}, 1),
    ("paper + actuator_tau 0.2, 1-sample delay, delay_steps 0", PAPER, {"actuator_tau": 0.2}, 1),
    ("calibrated (identified on this plant)", "identified", {}, 0),
    ("calibrated, 1-sample delay, delay_steps 1", "identified", {"delay_steps": 1}, 1),
)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", help="plant FMU (default: fmus/vehicle.fmu)")
    parser.add_argument("--tau-steer", type=float, default=0.2, help="plant lag, s")
    args = parser.parse_args()
    plant = args.plant or str(build_scenario().plant)
    lag = {"tau_steer": args.tau_steer}
    with tempfile.TemporaryDirectory() as folder:
        identified = identify_plant(plant, parameters=lag).write(Path(folder) / "model.toml")
        rows = _runs(plant, lag, str(identified))
    with pd.option_context("display.width", 200, "display.max_colwidth", 60):
        print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.4f}"))


def _runs(plant: str, lag: dict, identified: str) -> list[dict]:
    rows = []
    for maneuver in ("dlc", "lane_change"):
        for speed in (36.0, 54.0):
            for label, model, controller, delay in CASES:
                scenario = build_scenario(
                    plant=plant, maneuver=maneuver, speed_kmh=speed, controller=controller,
                    steering_delay_steps=delay, plant_parameters=lag,
                    controller_model=identified if model == "identified" else model,
                )  # fmt: skip
                s = run_closed_loop(scenario).summary
                rows.append(
                    {
                        "maneuver": maneuver,
                        "km/h": speed,
                        "case": label,
                        "completed": s.completed,
                        "max |e_lat| m": s.max_abs_lateral_error_m,
                        "RMS e_lat m": s.rms_lateral_error_m,
                        "reason": s.reason,
                    }
                )
                print(rows[-1], flush=True)
    return rows


if __name__ == "__main__":
    main()
