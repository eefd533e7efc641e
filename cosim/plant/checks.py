"""What the master accepts from an FMU and a mapping: one set of checks for inspect and run.

`cosim inspect` lists every problem :func:`plant_problems` finds; `cosim run` (and tune, grid
and compare before they start workers) raises the first one. Both therefore say the same
thing in the same words. :func:`start_value_problem` is also what :meth:`FMUPlant.start`
applies to every start value it is given.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping as MappingType
from dataclasses import dataclass
from typing import Any

from cosim.errors import CosimError, FMUError, MappingError
from cosim.plant.fmu_file import FMUFile
from cosim.plant.mapping import Mapping, effective_interface, expression_names

FLOAT_TYPES = ("Real", "Float64", "Float32")
INTEGER_TYPES = (
    "Integer", "Enumeration", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
    "UInt64",
)  # fmt: skip
OUTPUT_CAUSALITIES = ("output", "local")
INSPECT_SPEED_MPS = 10.0  # m/s: where inspect evaluates [initial_speed] expressions


@dataclass(frozen=True)
class Problem:
    """One reason the master would refuse the plant: ``subject`` is a signal or variable."""

    subject: str
    message: str
    kind: type[CosimError] = MappingError

    def error(self) -> CosimError:
        return self.kind(self.message)


def unknown_variable(name: str, variables: MappingType[str, Any], fmu_name: str) -> str:
    """The message for a name the FMU does not have, with close matches."""
    close = difflib.get_close_matches(name, list(variables), n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return f"{fmu_name} has no variable named {name!r}{hint}"


def is_settable(var: Any) -> bool:
    """Whether a start value may be set before initialisation (FMI 2.0/3.0 rules)."""
    if var.variability == "constant" or var.initial == "calculated":
        return False
    if var.causality == "input":
        return True
    if var.causality == "parameter":
        return var.variability in ("fixed", "tunable")
    return var.causality in ("local", "output") and var.initial in ("exact", "approx")


def variable_range(var: Any) -> tuple[float, float]:
    """``min`` and ``max`` of a variable from modelDescription.xml (its own or its type's)."""
    bounds = []
    for key, default in (("min", -math.inf), ("max", math.inf)):
        raw = getattr(var, key, None)
        if raw is None and getattr(var, "declaredType", None) is not None:
            raw = getattr(var.declaredType, key, None)
        try:
            bounds.append(default if raw is None else float(raw))
        except (TypeError, ValueError):
            bounds.append(default)
    return bounds[0], bounds[1]


def start_value_problem(
    variables: MappingType[str, Any], name: str, value: Any, fmu_name: str
) -> str | None:
    """Why ``value`` cannot be the start value of ``name``, or None when it can."""
    var = variables.get(name)
    if var is None:
        return unknown_variable(name, variables, fmu_name)
    if not is_settable(var):
        return (
            f"{name!r} has no settable start value (causality {var.causality}, "
            f"variability {var.variability}, initial {var.initial})"
        )
    if isinstance(value, bool) and var.type == "Boolean":
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"value for {name!r} must be a finite number, got {value!r}"
    if not math.isfinite(value):
        return f"value for {name!r} must be a finite number, got {value!r}"
    if var.type in INTEGER_TYPES + ("Boolean",) and float(value) != int(value):
        return f"value for {name!r} ({var.type}) must be a whole number, got {value!r}"
    if var.type not in FLOAT_TYPES + INTEGER_TYPES + ("Boolean",):
        return f"cannot set {name!r}: unsupported variable type {var.type}"
    lo, hi = variable_range(var)
    if not lo <= value <= hi:
        return (
            f"start value {value:g} for {name!r} is outside its range [{lo:g}, {hi:g}] in "
            f"{fmu_name}'s modelDescription.xml"
        )
    return None


def _signal_problems(fmu: FMUFile, mapping: Mapping) -> list[Problem]:
    variables = {v.name: v for v in fmu.model_description.modelVariables}
    name = fmu.path.name
    problems = []
    optional = {s.name for s in mapping.outputs.values() if s.optional}
    missing = [n for n in mapping.plant_variables() if n not in variables and n not in optional]
    if missing:
        hint = ""
        if len(missing) == 1:
            hint = unknown_variable(missing[0], variables, name).partition(";")[2]
            hint = f";{hint}" if hint else ""
        problems.append(
            Problem(
                missing[0],
                f"mapping {mapping.source} names variable(s) {', '.join(missing)} that "
                f"{name} does not have{hint}",
            )
        )
    types = " or ".join(t for t in FLOAT_TYPES if fmu.fmi_version.startswith("3") or t == "Real")
    for table, signals, causalities in (
        ("inputs", mapping.inputs, ("input",)),
        ("outputs", mapping.outputs, OUTPUT_CAUSALITIES),
    ):
        for signal, entry in signals.items():
            var = variables.get(entry.name)
            if var is None:
                continue
            if var.causality not in causalities:
                what = "input" if table == "inputs" else "output or local"
                problems.append(
                    Problem(
                        signal,
                        f"mapping {mapping.source}: {table}.{signal} = {entry.name!r} of {name} "
                        f"has causality {var.causality}; expected {what}",
                    )
                )
            elif var.type not in FLOAT_TYPES or (
                var.type == "Float32" and fmu.fmi_version == "2.0"
            ):
                problems.append(
                    Problem(
                        signal,
                        f"mapping {mapping.source}: {table}.{signal} = {entry.name!r} of {name} "
                        f"is {var.type}; signals must be {types}",
                    )
                )
    return problems


def _start_problems(
    fmu: FMUFile,
    mapping: Mapping,
    parameters: MappingType[str, float],
    speed_mps: float | None,
) -> list[Problem]:
    variables = {v.name: v for v in fmu.model_description.modelVariables}
    name = fmu.path.name
    problems = []
    values = {**mapping.parameters, **dict(parameters)}
    for var_name, value in values.items():
        problem = start_value_problem(variables, var_name, value, name)
        if problem and var_name in variables:
            problems.append(Problem(var_name, problem, FMUError))
        elif problem and var_name not in mapping.parameters:
            problems.append(Problem(var_name, problem, FMUError))
    env = {**parameter_defaults(variables), **values}
    for var_name, expr in mapping.initial_speed.items():
        where = f"{mapping.source}: [initial_speed] {var_name}"
        unknown = [n for n in expression_names(expr) if n != "v" and n not in env]
        if unknown:
            problems.append(Problem(var_name, f"{where}: unknown name {unknown[0]!r} in {expr!r}"))
            continue
        if var_name not in variables:
            continue
        if not is_settable(variables[var_name]):
            problems.append(
                Problem(var_name, start_value_problem(variables, var_name, 0.0, name), FMUError)
            )
            continue
        if speed_mps is None:
            continue
        try:
            value = mapping.start_values(speed_mps, env, only=var_name)[var_name]
        except MappingError as exc:
            problems.append(Problem(var_name, str(exc)))
            continue
        problem = start_value_problem(variables, var_name, value, name)
        if problem:
            problems.append(
                Problem(
                    var_name, f"{where} = {expr!r} at v = {speed_mps:g} m/s: {problem}", FMUError
                )
            )
    return problems


def parameter_defaults(variables: MappingType[str, Any]) -> dict[str, float]:
    """Start values of the real parameters (the names ``[initial_speed]`` may use)."""
    result = {}
    for var in variables.values():
        if var.causality == "parameter" and var.start is not None:
            try:
                result[var.name] = float(var.start)
            except (TypeError, ValueError):
                continue
    return result


def plant_problems(
    fmu: FMUFile,
    mapping: Mapping,
    interface: str = "auto",
    *,
    parameters: MappingType[str, float] | None = None,
    speed_mps: float | None = None,
) -> list[Problem]:
    """Everything the master would refuse about ``fmu`` driven through ``mapping``.

    ``interface`` is the one asked for ("auto" defers to the mapping's ``interface`` key);
    ``parameters`` are extra start values (a scenario's plant parameters); with ``speed_mps``
    (m/s) the ``[initial_speed]`` expressions are evaluated and range-checked too.
    """
    problems = []
    try:
        fmu.choose_interface(effective_interface(interface, mapping))
    except FMUError as exc:
        problems.append(Problem("interface", str(exc), FMUError))
    problems += _signal_problems(fmu, mapping)
    problems += _start_problems(fmu, mapping, parameters or {}, speed_mps)
    return problems


def raise_first(problems: list[Problem]) -> None:
    """Raise the first problem as its typed one-line error (what `run` does)."""
    if problems:
        raise problems[0].error()


def trial_start_problems(
    fmu: FMUFile, mapping: Mapping, interface: str = "auto", speed_mps: float = INSPECT_SPEED_MPS
) -> list[Problem]:
    """Instantiate and initialise the FMU as a run would (at ``speed_mps``, m/s): what only the
    FMU itself can reveal, such as a start value it drops or a library that fails to load."""
    from cosim.plant.fmu_plant import FMUPlant
    from cosim.plant.mapped_plant import MappedPlant

    try:
        with FMUPlant(fmu.path, interface=effective_interface(interface, mapping)) as plant:
            MappedPlant(plant, mapping).start(speed_mps)
    except CosimError as exc:
        return [Problem("initialisation", str(exc), type(exc))]
    return []
