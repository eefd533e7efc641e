"""The printed account of an identification: each parameter with its source and standard
error, the per-speed spread, the residual, the validation error, and warnings."""

from __future__ import annotations

import math

from cosim.identify.limit import SHAPE_BOUNDS
from cosim.identify.model_file import IdentifiedModel

__all__ = ["SPREAD_WARNING", "format_report", "warnings"]

UNITS = {"m": "kg", "Iz": "kg m2", "Ccf": "N/rad", "Ccr": "N/rad", "lf": "m", "lr": "m",
         "tau": "s", "mu": "", "tyre_shape": ""}  # fmt: skip
SPREAD_WARNING = 0.15  # relative spread of the per-speed fits that earns a warning
TAU_SPREAD_FLOOR_S = 0.005  # a spread of the lag below this is no warning (a tenth of T)
KINEMATIC = "the plant shows no measurable tyre slip (a kinematic model?)"
VALIDATION_WARNING = 0.2  # validation NRMSE that earns a warning


def _value(model: IdentifiedModel, name: str) -> float:
    return model.actuator_tau if name == "tau" else getattr(model.vehicle, name)


def _spread(model: IdentifiedModel, name: str) -> tuple[float, float] | None:
    if name not in ("Ccf", "Ccr", "Iz", "tau") or model.sources.get(name) != "fitted":
        return None
    values = [getattr(s, name) for s in model.per_speed]
    return min(values), max(values)


def _percent(table: dict[str, float]) -> str:
    return ", ".join(f"{name} {100 * value:.1f} %" for name, value in table.items())


def format_report(model: IdentifiedModel) -> str:
    """The fit as lines of text (what ``cosim identify`` prints)."""
    plant = model.plant
    lines = []
    if plant is not None:
        lines.append(
            f"plant {plant.file} (sha256 {plant.sha256[:12]}), mapping {plant.mapping}, "
            f"interface {plant.interface}"
            + (f", parameters {plant.parameters}" if plant.parameters else "")
        )
    tyres = "linear tyres" if math.isinf(model.vehicle.mu) else "saturating tyres"
    lines.append(
        f"model: 3-DOF bicycle, {tyres} (stiffness per tyre), first-order steering lag, "
        f"pure delay in samples of T = {model.sample_time_s:g} s"
    )
    lines.append(f"  {'parameter':<10}{'value':>14}  {'unit':<7}{'± 95 %':>11}  source")
    names = ("m", "Iz", "lf", "lr", "Ccf", "Ccr", "tau")
    if not math.isinf(model.vehicle.mu):
        names += ("mu", "tyre_shape")
    for name in names:
        value = _value(model, name)
        std = model.std.get(name)
        ci = f"{1.96 * std:.4g}" if std is not None else ""
        source = model.sources.get(name, "")
        spread = _spread(model, name)
        if spread is not None:
            source += f" (alone per speed: {spread[0]:.5g} .. {spread[1]:.5g})"
        lines.append(f"  {name:<10}{value:>14.6g}  {UNITS[name]:<7}{ci:>11}  {source}")
    profile = ", ".join(f"{d}: {100 * r:.1f} %" for d, r in enumerate(model.delay_residual_rms))
    source = model.sources.get("delay_steps", "")
    lines.append(
        f"  {'delay':<10}{model.delay_steps:>14d}  {'samples':<7}{'':>11}  {source}; "
        f"residual by delay {profile}"
    )
    per_speed = ", ".join(f"{s.speed_kmh:g} km/h {100 * s.residual_rms:.1f} %"
                          for s in model.per_speed)  # fmt: skip
    lines.append(
        f"fit residual: {100 * model.residual_rms:.1f} % RMS of the signals "
        f"(each speed alone: {per_speed})"
    )
    v = model.validation
    lines.append(
        f"validation ({v.test} at {v.speed_kmh:g} km/h, not used for fitting): RMS error "
        f"{_percent(v.nrmse)} of the signals; the paper's uncalibrated model: "
        f"{_percent(v.paper_nrmse)}"
    )
    lines.append(
        f"valid for {model.speed_min_kmh:g}-{model.speed_max_kmh:g} km/h and |ay| up to "
        f"{model.lateral_accel_max_mps2:.2g} m/s2 (the range tested)"
    )
    if model.limit is not None:
        lim = model.limit
        lines.append(
            f"limit ({lim.test} at {lim.speed_kmh:g} km/h): peak lateral acceleration "
            f"{lim.peak_lateral_accel_mps2:.3g} m/s2"
            + ("" if math.isinf(model.vehicle.mu) else
               f", axle curves within {100 * lim.residual_rms:.1f} % RMS of the axle loads")
        )  # fmt: skip
    lines += [f"warning: {w}" for w in warnings(model)]
    return "\n".join(lines)


def warnings(model: IdentifiedModel) -> list[str]:
    """What a user should look at before trusting the model."""
    out = []
    for name in model.at_bound:
        out.append(
            f"{name} ended on its search bound ({_value(model, name):.4g} {UNITS[name]}): "
            + (KINEMATIC if name in ("Ccf", "Ccr") else "the data do not pin it")
        )
    for name in ("Ccf", "Ccr", "Iz", "tau"):
        spread = _spread(model, name)
        value = _value(model, name)
        floor = TAU_SPREAD_FLOOR_S if name == "tau" else 0.0
        width = spread[1] - spread[0] if spread else 0.0
        if spread and value > 0 and width > max(SPREAD_WARNING * value, floor):
            out.append(
                f"{name} fitted per speed varies by {100 * width / value:.0f} % "
                f"({spread[0]:.4g} .. {spread[1]:.4g}): the plant departs from the model's "
                "structure; check the closed loop at the speeds you need"
            )
    if model.limit is not None and not model.limit.recovered:
        out.append(
            "the car did not come back to straight running after the limit test: it spins at "
            "its limit (the controller keeps the speed within the model's grip)"
        )
    if "tyre_shape" in model.sources and any(
        math.isclose(model.vehicle.tyre_shape, b) for b in SHAPE_BOUNDS
    ):
        out.append(
            f"tyre_shape ended on its search bound ({model.vehicle.tyre_shape:.3g}): the plant's "
            "axle curves are sharper or rounder than the model's"
        )
    worst = max(model.validation.nrmse.values(), default=0.0)
    if worst > VALIDATION_WARNING:
        out.append(
            f"validation error up to {100 * worst:.0f} %: the model predicts this plant poorly"
        )
    return out
