"""Options several commands share, and their typed hand-over to the scenario.

One help style (every default shown), one ``--out``/``--overwrite`` rule, one set of run,
controller and tuning options, and :func:`scenario_overrides`: the command line's values as a
:class:`~cosim.closedloop.overrides.ScenarioOverrides` (nothing leaves a command as an
untyped dict).
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from cosim.common.errors import CosimError

if TYPE_CHECKING:
    from cosim.closedloop.overrides import ScenarioOverrides
    from cosim.closedloop.scenario import Scenario

DEFAULT_WORKERS = 2
STORE_HELP = "cosim_evaluations.sqlite in the working folder"  # cosim.horizons.study.DEFAULT_STORE


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """One style for defaults: ``(default: X)`` after every option that has one."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if text and "(default" not in text and isinstance(action, argparse._StoreTrueAction):
            return f"{text} (default: off)"
        hidden = default is None or default is False or default == argparse.SUPPRESS  # not 0
        if not text or "(default" in text or hidden:
            return text
        if isinstance(default, list | tuple):
            default = " ".join(map(str, default))
        return f"{text} (default: {str(default).replace('%', '%%')})"


class SubParser(argparse.ArgumentParser):
    """Subcommand parsers share the help style of the main one."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)


def add_out_options(p: argparse.ArgumentParser, text: str) -> None:
    """``--out`` and ``--overwrite``: the one rule for output folders (cosim.common.output_dir)."""
    p.add_argument("--out", required=True, help=text)
    p.add_argument(
        "--overwrite", action="store_true",
        help="replace this command's results in an --out folder that already holds files",
    )  # fmt: skip
    p.set_defaults(checks_out_dir=True)


def add_run_options(
    p: argparse.ArgumentParser, *, multiple: bool = False, maneuver: bool = True
) -> None:
    """Options shared by run-like commands: plant, mapping, manoeuvre, speed, sample time."""
    p.add_argument("--plant", help="plant FMU, or a shipped one by name: vehicle, vehicle_planar "
                   "(default: the shipped vehicle.fmu)")  # fmt: skip
    p.add_argument(
        "--mapping", help="mapping TOML for a third-party plant (default: the built-in one)"
    )
    p.add_argument(
        "--interface", choices=["auto", "me", "cs"],
        help=(
            "FMI interface to use; auto prefers Co-Simulation when the FMU has both, as FMPy "
            "does (default: auto)"
        ),
    )  # fmt: skip
    p.add_argument(
        "--scenario", help="scenario TOML with the same settings; flags override it (default: none)"
    )
    many: dict = {"nargs": "+"} if multiple else {}
    speed_help = "speed in km/h (default: 36)" if maneuver else "speeds in km/h (default: 36 54)"
    if maneuver:
        p.add_argument(
            "--maneuver", help="dlc | lane_change | circle | iso3888_1 (default: dlc)", **many
        )
    p.add_argument("--speed", type=float, help=speed_help, **many)
    p.add_argument("--T", type=float, help="controller sample time in s (default: 0.05)")
    p.add_argument("--duration", type=float, help="run length in s (default: to path end)")
    p.add_argument(
        "--paper-bounds", action="store_true",
        help="use the paper's |delta| <= 2.5 deg (default: off; see --steering-bound)",
    )  # fmt: skip
    p.add_argument(
        "--steering-bound", type=float, metavar="DEG",
        help="bound on the road-wheel angle |delta| in deg (default: the controller model's: "
        "30 for the shipped plants, else 10)",
    )  # fmt: skip
    p.add_argument(
        "--controller-model", metavar="auto|paper|FILE",
        help="the controller's prediction model: auto (calibrated to a shipped plant, else the "
        "paper's), paper (uncalibrated), or a file from cosim identify (default: auto; "
        "compare: paper)",
    )  # fmt: skip


def add_controller_options(p: argparse.ArgumentParser) -> None:
    """The controller's ``[controller]`` keys and the master's steering delay as flags."""
    p.add_argument("--np", type=int, help="prediction horizon Np (default: 20)")
    p.add_argument("--nc", type=int, help="control horizon Nc (default: 5)")
    p.add_argument(
        "--actuator-tau", type=float,
        help="steering lag in the controller's model, s (default: the controller model's: "
        "identified for a shipped plant, else 0)",
    )  # fmt: skip
    p.add_argument(
        "--delay-steps", type=int,
        help="command delay the controller compensates, samples (default: the controller "
        "model's: identified for a shipped plant, else 0)",
    )  # fmt: skip
    p.add_argument("--qp-solver", choices=["daqp", "osqp"], help="QP solver (default: daqp)")
    p.add_argument(
        "--vehicle",
        action="append",
        metavar="NAME=VALUE",
        help="parameter of the controller's model, e.g. m=1900 (repeatable) (default: the "
        "controller model's: identified for a shipped plant, else the paper's Table 1)",
    )
    p.add_argument(
        "--steering-delay-steps",
        type=int,
        help="samples the master delays the applied steering (default: 0)",
    )


def add_path_option(p: argparse.ArgumentParser, note: str = "") -> None:
    """``--path``: a waypoint file instead of ``--maneuver``."""
    p.add_argument("--path", help=f"waypoint CSV (X, Y[, speed, psi]) instead of --maneuver{note} "
                   "(default: none)")  # fmt: skip


def add_tuning_options(
    p: argparse.ArgumentParser, *, optimizer: bool, several: bool = True
) -> None:
    """The horizon domain, fitness weights, engine, store and (with ``optimizer``) the
    optimizer's settings of tune, grid and compare."""
    p.add_argument("--np-range", nargs=2, type=int, default=[5, 60], metavar=("LO", "HI"),
                   help="Np domain")  # fmt: skip
    p.add_argument("--nc-range", nargs=2, type=int, default=[1, 30], metavar=("LO", "HI"),
                   help="Nc domain; Nc <= Np is enforced")  # fmt: skip
    if not optimizer or several:
        p.add_argument("--combine", default="sum",
                       help="how several scenarios combine: sum | max | mean+std")  # fmt: skip
        p.add_argument("--k", type=float, default=1.0,
                       help="k of --combine mean+std: mean + k * std, k >= 0")  # fmt: skip
        p.add_argument("--perturbations", metavar="FILE",
                       help="perturbation TOML: tune over every scenario under each "
                       "perturbation (robust tuning) (default: none)")  # fmt: skip
    p.add_argument("--w-lat", type=float, default=1.0, help="weight of mean |lateral error| (m)")
    p.add_argument("--w-yaw", type=float, default=1.0, help="weight of mean |yaw error| (rad)")
    p.add_argument("--workers", type=int,
                   help=f"local worker processes, >= 1 (default: {DEFAULT_WORKERS})")  # fmt: skip
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT|local[:N]",
                   help="a Dask scheduler to run on (the 'distributed' extra), or local:N for N "
                   "Dask workers on this machine, scheduler out of this process (default: "
                   "none: a local process pool)")  # fmt: skip
    p.add_argument("--store", help=f"evaluation store, SQLite (default: {STORE_HELP})")
    add_out_options(p, "output folder")
    p.set_defaults(out_note="evaluations in the store are not simulated again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    if optimizer:
        p.add_argument("--optimizer", default="issa", help="issa | ssa | pso | woa")
        p.add_argument("--pop", type=int, default=30, help="population size")
        p.add_argument("--iters", type=int, default=50, help="iterations")
        p.add_argument("--seed", type=int, default=0, help="random seed")
        p.add_argument("--search", choices=["fraction", "unit", "box"], default="fraction",
                       help="how the optimizer searches (Np, Nc): Nc as a fraction of Np, "
                       "the unit square, or the paper's box with repair")  # fmt: skip


def scenario_overrides(args: argparse.Namespace) -> ScenarioOverrides:
    """The scenario settings a command's flags give (``None`` where a flag was not given)."""
    from cosim.closedloop.overrides import ScenarioOverrides

    controller = controller_flags(args) if hasattr(args, "actuator_tau") else {}
    if args.steering_bound is not None:
        if args.paper_bounds:
            raise CosimError("--steering-bound and --paper-bounds exclude each other")
        controller["delta_max"] = steering_bound(args.steering_bound)
    return ScenarioOverrides(
        plant=args.plant, mapping=args.mapping, interface=args.interface,
        duration=args.duration, T=args.T, paper_bounds=args.paper_bounds,
        path=getattr(args, "path", None),
        np=getattr(args, "np", None), nc=getattr(args, "nc", None),
        steering_delay_steps=getattr(args, "steering_delay_steps", None),
        controller=controller or None, controller_model=args.controller_model,
    )  # fmt: skip


def controller_flags(args: argparse.Namespace) -> dict[str, Any]:
    """``[controller]`` settings given as flags (same names as the TOML keys)."""
    flags: dict[str, Any] = {
        key: getattr(args, key)
        for key in ("actuator_tau", "delay_steps", "qp_solver")
        if getattr(args, key) is not None
    }
    if args.vehicle:
        flags["vehicle"] = dict(key_value(item, "--vehicle") for item in args.vehicle)
    return flags


def steering_bound(degrees: float) -> float:
    """``--steering-bound DEG`` in rad, or a one-line error outside (0, 90) deg."""
    if not 0.0 < degrees < 90.0:
        raise CosimError(
            f"--steering-bound must be an angle in deg between 0 and 90, got {degrees:g}"
        )
    return math.radians(degrees)


def key_value(item: str, flag: str) -> tuple[str, float]:
    """``NAME=NUMBER`` of a repeatable flag, or a one-line error naming the flag."""
    key, sep, value = item.partition("=")
    try:
        if not sep or not key:
            raise ValueError
        return key.strip(), float(value)
    except ValueError:
        raise CosimError(f"{flag} expects NAME=NUMBER (e.g. m=1900), got {item!r}") from None


def print_scenario_model(scenario: Scenario, speeds_kmh: list[float] | None = None) -> None:
    """The scenario's controller model on one line, with notes where its speeds (default the
    scenario's) or plant parameters leave the model's record (``cosim run`` prints it too)."""
    from cosim.identify.model_choice import describe_model

    print(describe_model(scenario.controller_model, scenario.plant, scenario.mapping,
                         speeds_kmh=speeds_kmh or [scenario.speed_kmh],
                         plant_parameters=scenario.plant_parameters))  # fmt: skip


def number(value: float | None, spec: str) -> str:
    """``value`` formatted with ``spec``, or ``n/a``."""
    return "n/a" if value is None else format(value, spec)


def degrees(value_rad: float | None) -> str:
    """An angle given in rad, printed in degrees (as in the plots)."""
    return "n/a" if value_rad is None else f"{math.degrees(value_rad):.2f}"
