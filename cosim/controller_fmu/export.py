"""Export the controller ``cosim run`` would use as a standalone Co-Simulation FMU.

:func:`export_controller` resolves the scenario's controller exactly as the closed loop
does (:class:`cosim.closedloop.loop.Loop`: the scenario's controller settings with the
calibrated model, its reference, horizon schedule and the plant's speed loop), turns it into
the C controller's settings (:func:`controller.native_controller.controller_settings`) and
writes them, the model description, the compiled binary and its sources into one FMU.
What the C step cannot run, or a mapping a plain master could not reproduce, is refused.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controller import sample_record as sr
from controller.grip_speed import target_speed
from controller.native_controller import controller_settings
from controller.reference import Reference
from cosim.closedloop.scenario import Scenario
from cosim.common.errors import FMUError, ScenarioError
from cosim.controller_fmu import build, variables
from cosim.controller_fmu.archive import RESOURCE, SUMMARY
from cosim.controller_fmu.description import Interface, model_description
from cosim.controller_fmu.resources import VERSION, write_resources
from cosim.plant import MappedPlant, open_plant

__all__ = ["Export", "export_controller"]

FMI_VERSIONS = ("2", "3")
EXCHANGED = ("X", "Y", "psi", "vx", "vy", "r")  # plant outputs the FMU reads


@dataclass
class Export:
    """What was written: the FMU, its size [bytes], its interface and the notes for the user."""

    path: Path
    size: int
    interface: Interface
    notes: list[str] = field(default_factory=list)


def _check_mapping(plant: MappedPlant, measured_wheel: bool) -> None:
    """The FMU reads canonical signals in SI units and writes canonical commands: a mapping
    that reconstructs or converts one of them cannot be reproduced by a master that wires
    the plant's variables to the FMU's."""
    mapping = plant.mapping
    for name in EXCHANGED:
        if name in plant.reconstructed:
            raise ScenarioError(
                f"the plant has no {name} output (the master reconstructs it from X, Y, psi); "
                "a controller FMU reads it as an input: export for a plant that outputs it"
            )
    signals = [*EXCHANGED, *(("delta_wheel",) if measured_wheel else ())]
    entries = [(n, mapping.outputs[n]) for n in signals]
    entries += [(n, s) for n, s in mapping.inputs.items()]
    for name, signal in entries:
        if (signal.scale, signal.offset) != (1.0, 0.0):
            raise ScenarioError(
                f"the mapping converts {name} (scale {signal.scale:g}, offset "
                f"{signal.offset:g}); a controller FMU exchanges the canonical signals "
                "unconverted: export for a mapping without scale and offset"
            )


def _summary(scenario: Scenario, config, reference, schedule, plant, fmi: str) -> bytes:
    """``resources/scenario.json``: what the FMU was exported from (for ``cosim inspect``)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        tool = f"mpc-cosim {version('mpc-cosim')}"
    except PackageNotFoundError:
        tool = "mpc-cosim (version unknown: not installed)"
    data = {
        "format": f"mpc-cosim controller FMU {VERSION}", "tool": tool,
        "fmi": f"{fmi}.0", "T_s": config.T, "np": config.np, "nc": config.nc,
        "horizons": None if schedule is None else [
            {"np": b.np, "nc": b.nc, "label": b.label()} for b in schedule.bands],
        "longitudinal_kind": plant.longitudinal_kind if plant.has_longitudinal else None,
        "measured_wheel": "delta_wheel" in plant.extra_outputs,
        "start_pose": reference.start_pose, "path_length_m": reference.path.length,
        "path_closed": reference.path.closed, "track_widths": _widths(reference) is not None,
        "scenario": scenario.to_dict(),
        "controller": config.to_dict(),
    }  # fmt: skip
    return (json.dumps(data, indent=1, default=str) + "\n").encode()


def _settings(scenario: Scenario, plant: MappedPlant):
    """Config, reference, schedule, the C settings and the notes of the export, as the closed
    loop builds them (the target speed capped by the model's grip, as a run caps it)."""
    from cosim.closedloop.loop import speed_holder
    from cosim.closedloop.schedule_file import load_schedule
    from cosim.closedloop.watch import grip_cap_note

    config = scenario.mpc_config()
    if config.qp_solver != "daqp":
        raise ScenarioError(
            f"qp_solver {config.qp_solver!r} cannot be exported: the controller FMU is the C "
            'step, which solves with DAQP (qp_solver = "daqp")'
        )
    reference = scenario.reference()
    schedule = None if scenario.horizons is None else load_schedule(scenario.horizons)
    measured = "delta_wheel" in plant.extra_outputs
    _check_mapping(plant, measured)
    holder = speed_holder(plant, scenario, config.T)
    capped = target_speed(reference.speed, reference.path, config.vehicle, holder)
    settings, arrays = controller_settings(
        config, reference.path, capped, holder, schedule, s_start=reference.start_s,
        supervision=sr.NO_STOPS, measured_wheel=measured,
    )  # fmt: skip
    notes = []
    if capped is not reference.speed:
        notes.append(grip_cap_note(reference.speed, capped, config.vehicle.mu))
    return config, reference, schedule, settings, arrays, notes


def _widths(reference: Reference) -> np.ndarray | None:
    """The track's (left, right) widths [m] at the path's nodes, if its file has them."""
    waypoints = reference.waypoints
    if waypoints is None or not waypoints.has_widths:
        return None
    return np.column_stack(waypoints.widths(reference.path.s))


def _identifier(out: Path) -> str:
    """The model identifier: the file name as a C identifier."""
    name = "".join(c if c.isalnum() or c == "_" else "_" for c in out.stem) or "controller"
    return name if not name[0].isdigit() else f"mpc_{name}"


def export_controller(scenario: Scenario, out: str | Path, fmi: str = "3") -> Export:
    """Write the controller of ``scenario`` as an FMI ``fmi`` ("2" or "3") Co-Simulation
    FMU at ``out``. ScenarioError for what cannot be exported, FMUError for a failed build."""
    if fmi not in FMI_VERSIONS:
        raise ScenarioError(f"--fmi must be 2 or 3, got {fmi!r}")
    out = Path(out)
    plant = open_plant(scenario.plant, scenario.mapping, interface=scenario.interface)
    try:
        config, reference, schedule, settings, _arrays, notes = _settings(scenario, plant)
        v0 = reference.speed(reference.start_s)
        starts = variables.input_start(v0)
        widths = _widths(reference)
        body = write_resources(settings, "", reference.start_pose, starts, widths)
        token = "{" + hashlib.sha256(f"{fmi} {body}".encode()).hexdigest()[:32] + "}"
        kind = plant.longitudinal_kind if plant.has_longitudinal else None
        summary = _summary(scenario, config, reference, schedule, plant, fmi)
        measured = bool(settings.measured_wheel)
    finally:
        plant.close()
    try:
        library = build.binary().read_bytes()
    except OSError as exc:
        raise FMUError(f"the controller FMU's binary cannot be built: {exc}") from None
    sources = build.sources(fmi)
    tuning = {name: getattr(settings.mpc, name) for name in variables.TUNABLES}
    interface = Interface(
        model_identifier=_identifier(out), token=token,
        description=f"LTV-MPC path tracking controller (Np {config.np}, Nc {config.nc}, "
        f"T {config.T:g} s), exported by mpc-cosim",
        T=config.T, inputs=variables.inputs(measured, v0),
        outputs=variables.outputs(kind), tunables=variables.tunables(tuning),
        generation_tool="mpc-cosim", source_files=sorted(n for n in sources if n.endswith(".c")),
    )  # fmt: skip
    files = {f"sources/{name}": data for name, data in sources.items()}
    files["documentation/licenses/DAQP-LICENSE.txt"] = sources["daqp/LICENSE"]
    files["modelDescription.xml"] = model_description(interface, fmi)
    files[RESOURCE] = write_resources(settings, token, reference.start_pose, starts,
                                      widths).encode()  # fmt: skip
    files[SUMMARY] = summary
    files[f"binaries/{build.PLATFORM_DIRS[fmi]}/{interface.model_identifier}.so"] = library
    build.write_fmu(out, files)
    if scenario.steering_delay_steps:
        notes.append(f"the run's steering_delay_steps = {scenario.steering_delay_steps} is the "
                     "master's transport delay, not part of the controller FMU")  # fmt: skip
    if not math.isfinite(config.eps_max):
        notes.append("eps_max is infinite: not a tunable parameter")
    return Export(out, out.stat().st_size, interface, notes)
