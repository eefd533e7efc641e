"""``cosim export-controller``: the controller ``cosim run`` would use, as a Co-Simulation
FMU (docs/controller_fmu.md)."""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from cosim.commands.options import (
    add_controller_options,
    add_path_option,
    add_run_options,
    print_scenario_model,
    scenario_overrides,
)
from cosim.common.errors import CosimError
from cosim.common.output_dir import check_output_file

NAME = "export-controller"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help="export the run's controller as a Co-Simulation FMU")
    add_run_options(p)
    add_controller_options(p)
    add_path_option(p)
    p.add_argument("--horizons", help="horizon schedule TOML (default: none)")
    p.add_argument("--out", required=True, help="FMU to write, e.g. mpc.fmu")
    p.add_argument("--fmi", choices=["2", "3"], default="3", help="FMI version")
    p.add_argument(
        "--system-structure", metavar="XML",
        help="also write an OSP system structure file of the loop with the run's plant, for "
        "libcosim (FMI 2.0 plant and --fmi 2) (default: none)",
    )  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="replace files that exist")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from cosim.closedloop import load_scenario
    from cosim.controller_fmu.export import export_controller

    if args.horizons and (args.np is not None or args.nc is not None):
        raise CosimError("--horizons and --np/--nc exclude each other: the schedule sets them")
    for option, target in (("--out", args.out), ("--system-structure", args.system_structure)):
        if target is not None:
            check_output_file(target, option=option, overwrite=args.overwrite)
    if args.system_structure and args.fmi != "2":
        raise CosimError("--system-structure is for libcosim, which runs FMI 2.0: add --fmi 2")
    overrides = replace(
        scenario_overrides(args), maneuver=args.maneuver, speed_kmh=args.speed,
        horizons=args.horizons,
    )  # fmt: skip
    scenario = load_scenario(args.scenario, overrides) if args.scenario else overrides.apply()
    if args.system_structure:
        from cosim.controller_fmu.system_structure import check_plant

        check_plant(Path(scenario.plant))
    print_scenario_model(scenario)
    start = time.perf_counter()
    result = export_controller(scenario, args.out, args.fmi)
    seconds = time.perf_counter() - start
    i = result.interface
    print(
        f"wrote {result.path} (FMI {args.fmi}.0 Co-Simulation, {result.size / 1024:.0f} KiB, "
        f"{seconds:.1f} s): T = {i.T:g} s, inputs {' '.join(v.name for v in i.inputs)}; "
        f"{len(i.outputs)} outputs; {len(i.tunables)} tunable parameters"
    )
    for note in result.notes:
        print(f"note: {note}")
    if args.system_structure:
        from cosim.controller_fmu.system_structure import write_system_structure

        reference = scenario.reference()
        written = write_system_structure(
            scenario, result.path, [v.name for v in i.inputs],
            reference.speed(reference.start_s), i.T, args.system_structure,
        )  # fmt: skip
        print(f"wrote {written}")
    return 0
