"""Steering lag and delay on the vehicle FMU: the table of docs/controller.md.

The plant's actuator lag is ``tau_steer = 0.2`` s; for the double lane change and the lane
change at 36 and 54 km/h the textbook controller runs with an ideal actuator model, with
``actuator_tau = 0.2``, and with a real one-sample steering delay in the master, compensated
(``delay_steps = 1``) or not.

    python benchmarks/run_actuator_cases.py [--plant fmus/vehicle.fmu]
"""

from __future__ import annotations

import argparse

import pandas as pd

from cosim.closedloop import build_scenario, run_closed_loop

CASES = (
    ("ideal actuator model", {}, 0),
    ("actuator_tau 0.2", {"actuator_tau": 0.2}, 0),
    ("1-sample delay, delay_steps 1", {"actuator_tau": 0.2, "delay_steps": 1}, 1),
    ("1-sample delay, delay_steps 0", {"actuator_tau": 0.2}, 1),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", help="plant FMU (default: fmus/vehicle.fmu)")
    parser.add_argument("--tau-steer", type=float, default=0.2, help="plant lag, s")
    args = parser.parse_args()
    rows = []
    for maneuver in ("dlc", "lane_change"):
        for speed in (36.0, 54.0):
            for label, controller, delay in CASES:
                scenario = build_scenario(
                    plant=args.plant, maneuver=maneuver, speed_kmh=speed, controller=controller,
                    steering_delay_steps=delay, plant_parameters={"tau_steer": args.tau_steer},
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
    with pd.option_context("display.width", 200, "display.max_colwidth", 60):
        print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.4f}"))


if __name__ == "__main__":
    main()
