"""``cosim robustness``: one controller setting over a plant perturbation set."""

from __future__ import annotations

import argparse

from cosim.commands.options import (
    add_controller_options,
    add_out_options,
    add_run_options,
    print_scenario_model,
    scenario_overrides,
)

NAME = "robustness"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(NAME, help="one controller setting over plant perturbations")
    add_run_options(p, multiple=True)
    add_controller_options(p)
    p.add_argument("--perturbations", help="perturbation TOML (default: the shipped textbook set)")
    add_out_options(p, "output folder, e.g. runs/robustness")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from cosim.closedloop import load_scenario
    from cosim.robustness import load_perturbations, run_robustness

    perturbations = load_perturbations(args.perturbations)
    overrides = scenario_overrides(args)
    base = load_scenario(args.scenario, overrides) if args.scenario else overrides.apply()
    print_scenario_model(base, args.speed)
    table = run_robustness(
        base, perturbations, args.out, maneuvers=args.maneuver, speeds_kmh=args.speed, report=print
    )
    failed = int((~table["completed"]).sum())
    print(
        f"{len(table)} runs, {failed} failed; wrote robustness.csv, robustness.md and "
        f"robustness.png to {args.out}"
    )
    return 0
