"""``cosim identify``: fit the controller's prediction model to a plant FMU.

The command line of :func:`cosim.identify.identify_plant`; ``run(args)`` returns the exit
code (0). User errors are raised as :class:`cosim.common.errors.CosimError`
(one line, exit 2 in the caller), progress goes to stderr and the report to stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.commands.options import key_value, steering_bound
from cosim.common.output_dir import check_output_file

__all__ = ["add_parser", "run"]

NAME = "identify"

EPILOG = (
    "Runs open-loop steering tests on the plant (a step and a multisine at each --speeds, "
    "random steps at --validation-speed, a ramp steer to the limit at --limit-speed), fits "
    "the controller's bicycle model (cornering stiffnesses, steering lag, pure delay, and "
    "the friction and shape of its saturating tyres), prints the fit and writes a model "
    "file for --controller-model."
)


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The ``identify`` subcommand and its options."""
    p = subparsers.add_parser(
        NAME, help="fit the controller's prediction model to a plant FMU", epilog=EPILOG
    )
    p.add_argument("--plant", required=True,
                   help="plant FMU, or a shipped one by name: vehicle, vehicle_planar")  # fmt: skip
    p.add_argument("--mapping", help="mapping TOML (default: the built-in vehicle mapping)")
    p.add_argument("--interface", choices=["auto", "me", "cs"], default="auto",
                   help="FMI interface; auto takes the mapping's interface key, else prefers "
                   "Co-Simulation (as FMPy)")  # fmt: skip
    p.add_argument("--out", required=True, help="controller-model TOML file to write")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--vehicle", action="append", metavar="NAME=VALUE",
                   help="known vehicle data, winning over the FMU's: m (kg), Iz (kg m2), "
                        "lf, lr (m); repeatable (default: the FMU's parameters)")  # fmt: skip
    p.add_argument("--plant-parameter", action="append", metavar="NAME=VALUE",
                   help="FMU parameter value for the tests, e.g. tau_steer=0.2 (default: the "
                   "FMU's)")  # fmt: skip
    p.add_argument("--speeds", type=float, nargs="+", metavar="KMH",
                   help="fitting speeds in km/h (default: 36 72 120); their range is the "
                        "model's range of validity")  # fmt: skip
    p.add_argument(
        "--validation-speed",
        type=float,
        default=90.0,
        metavar="KMH",
        help="speed of the validation test, km/h",
    )
    p.add_argument(
        "--sample-time",
        type=float,
        default=0.05,
        metavar="S",
        help="the controller's sample time T (s); the delay is counted in it",
    )
    p.add_argument("--lateral-accel", type=float, default=2.0, metavar="MPS2",
                   help="lateral acceleration the tests aim at (m/s2; keep it in the tyres' "
                        "linear range)")  # fmt: skip
    p.add_argument(
        "--max-delay", type=int, default=4, metavar="SAMPLES", help="longest pure delay tried"
    )
    p.add_argument("--steering-bound", type=float, metavar="DEG",
                   help="the vehicle's steering range (road-wheel lock), recorded as the "
                   "controller's bound on |delta| (default: the controller's, 10 deg)")  # fmt: skip
    p.add_argument("--fit-inertia", action="store_true",
                   help="fit Iz even where the FMU declares it")  # fmt: skip
    limit = p.add_mutually_exclusive_group()
    limit.add_argument("--limit-speed", type=float, default=72.0, metavar="KMH",
                       help="speed of the ramp steer to the handling limit, km/h")  # fmt: skip
    limit.add_argument("--no-limit", action="store_true",
                       help="no limit test: the model keeps linear tyres (mu = inf)")  # fmt: skip
    p.set_defaults(handler=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Identify, print the report, write ``--out``; returns 0."""
    from cosim.identify import DEFAULT_SPEEDS_KMH, identify_plant
    from cosim.identify.report import format_report

    out = check_output_file(args.out, overwrite=args.overwrite)
    bound = None if args.steering_bound is None else steering_bound(args.steering_bound)
    model = identify_plant(
        args.plant,
        args.mapping,
        args.interface,
        vehicle=_pairs(args.vehicle, "--vehicle"),
        parameters=_pairs(args.plant_parameter, "--plant-parameter"),
        speeds_kmh=args.speeds or DEFAULT_SPEEDS_KMH,
        validation_speed_kmh=args.validation_speed,
        T=args.sample_time,
        lateral_accel_mps2=args.lateral_accel,
        max_delay=args.max_delay,
        fit_inertia=True if args.fit_inertia else None,
        steering_bound_rad=bound,
        limit_speed_kmh=None if args.no_limit else args.limit_speed,
        progress=lambda line: print(line, file=sys.stderr, flush=True),
    )
    print(format_report(model))
    header = f"Controller model of {Path(args.plant).name}, written by cosim identify."
    model.write(out, header=header)
    print(f"wrote {out}")
    return 0


def _pairs(items: list[str] | None, flag: str) -> dict[str, float]:
    """``NAME=NUMBER`` items as a dict; a malformed one is a one-line error."""
    return dict(key_value(item, flag) for item in items or [])
