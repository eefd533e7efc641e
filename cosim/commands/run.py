"""``cosim run``: one closed-loop run, MPC steering and speed holding, written to a folder."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import TYPE_CHECKING

from cosim.commands.options import (
    add_controller_options,
    add_out_options,
    add_run_options,
    degrees,
    number,
    print_scenario_model,
    scenario_overrides,
)
from cosim.common.errors import CosimError
from cosim.common.interrupts import interrupted_exit_code

if TYPE_CHECKING:
    from cosim.closedloop.summary import RunSummary

NAME = "run"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help="one closed-loop run: MPC steering + speed holding")
    add_run_options(p)
    add_controller_options(p)
    p.add_argument(
        "--path", help="waypoint CSV (X, Y[, speed, psi]) instead of --maneuver (default: none)"
    )
    p.add_argument(
        "--horizons",
        help="horizon schedule TOML: Np, Nc switched by speed, docs/schedule.md (default: none)",
    )
    p.add_argument(
        "--controller-fmu",
        metavar="FMU",
        help="a controller FMU from cosim export-controller in place of the built-in "
        "controller; give the run the settings it was exported with (default: none)",
    )
    p.add_argument(
        "--coupling",
        choices=["sequential", "parallel"],
        help="sequential: the plant steps with the commands computed from its outputs "
        "at the step's start; parallel: with those of the sample before, as a master "
        "stepping both side by side does (default: sequential)",
    )
    add_out_options(p, "output folder, e.g. runs/dlc36")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (shown for runs longer than 2 s)")  # fmt: skip
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from cosim.closedloop import RunInterrupted, load_scenario, run_closed_loop, write_run

    if args.horizons and (args.np is not None or args.nc is not None):
        raise CosimError("--horizons and --np/--nc exclude each other: the schedule sets them")
    overrides = replace(
        scenario_overrides(args), maneuver=args.maneuver, speed_kmh=args.speed,
        horizons=args.horizons, controller_fmu=args.controller_fmu, coupling=args.coupling,
    )  # fmt: skip
    scenario = load_scenario(args.scenario, overrides) if args.scenario else overrides.apply()
    if args.speed is not None and scenario.has_speed_profile:
        raise CosimError(
            f"--speed {args.speed:g} would be ignored: the run has a speed profile "
            "(speed_profile or the path file's speed column); drop --speed or the profile"
        )
    print_scenario_model(scenario)
    try:
        with _progress_bar(args.no_progress) as progress:
            result = run_closed_loop(scenario, progress=progress, warn=_warn)
    except RunInterrupted as stop:
        write_run(stop.result, args.out, plots=not args.no_plots)
        print(f"interrupted: partial results in {args.out}", file=sys.stderr)
        return interrupted_exit_code()
    written = write_run(result, args.out, plots=not args.no_plots)
    s = result.summary
    print(
        f"{s.label}, Np={s.np} Nc={s.nc}: "
        f"{'completed' if s.completed else 'NOT completed'} ({s.reason}); "
        f"max |lateral error| {number(s.max_abs_lateral_error_m, '.4f')} m, "
        f"max |steering| {degrees(s.max_abs_steering_rad)} deg "
        f"(bound {degrees(s.steering_bound_rad)} deg, saturated {s.steering_saturated_steps} "
        f"steps), max |yaw error| {degrees(s.max_abs_yaw_error_rad)} deg, "
        f"QP failures {s.qp_failures}, real-time factor {number(s.real_time_factor, '.0f')}"
        + _along_track(s)
    )
    print(f"wrote {written.describe()} to {args.out}")
    if s.reason.startswith("plant failed"):
        print(f"error: {s.reason}", file=sys.stderr)
        return 2
    return 0 if s.completed else 1


@contextlib.contextmanager
def _progress_bar(off: bool) -> Iterator[Callable[[float], None] | None]:
    """A progress bar on stderr that shows itself once a run has lasted 2 s."""
    if off:
        yield None
        return
    from tqdm.auto import tqdm

    with tqdm(total=100, unit="%", delay=2.0, desc="run", leave=False) as bar:

        def progress(fraction: float) -> None:
            bar.update(round(100 * fraction) - bar.n)

        yield progress


def _warn(warning: str) -> None:
    print(f"warning: {warning}", file=sys.stderr)


def _along_track(s: RunSummary) -> str:
    """``; lap time 103.07 s, on track (smallest margin 4.41 m at s = 1290 m)``, as known."""
    text = "" if s.lap_time_s is None else f"; lap time {s.lap_time_s:.2f} s"
    if s.min_edge_margin_m is not None:
        where = f"{s.min_edge_margin_m:.2f} m at s = {s.min_edge_margin_s_m:.0f} m"
        state = "on track" if s.on_track else f"off track for {s.off_track_time_s:.2f} s"
        text += f", {state} (smallest margin to an edge {where})"
    return text
