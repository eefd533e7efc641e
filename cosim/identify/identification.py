"""``identify_plant``: fit the controller's prediction model to a plant FMU, open loop.

At each fitting speed: a small steering step (whose steady lateral acceleration measures the
plant's steering gain) and a multisine scaled by that gain to the target lateral
acceleration (inside the linear range of the tyres). The fit (:mod:`cosim.identify.fit`)
runs over all of them at once; each speed is also fitted alone (delay fixed), which shows
whether the parameters depend on speed. A validation test, random steering steps at a speed
between the fitting speeds, is not used for fitting: its error is the model's. Last, a ramp
steer to the handling limit (:mod:`cosim.identify.limit`) gives the friction coefficient and
the shape of the model's saturating tyres.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from collections.abc import Mapping as MappingType
from dataclasses import replace

import numpy as np

from controller import VehicleParams
from cosim.common.errors import IdentificationError
from cosim.common.validators import check_int, check_real
from cosim.identify.experiments import ExperimentRunner, Recording
from cosim.identify.fit import channel_errors, fit, fit_delays
from cosim.identify.limit import LimitFit, RampToLimit, fit_limit
from cosim.identify.model_file import IdentifiedModel
from cosim.identify.model_records import LimitRecord, PlantInfo, SpeedFit, Validation
from cosim.identify.onset import max_delay_from_onset
from cosim.identify.response import ModelParams
from cosim.identify.signals import multisine, random_steps, step_and_release
from cosim.identify.vehicle_data import VehicleData, resolve_vehicle_data
from cosim.plant import open_plant

__all__ = ["DEFAULT_SPEEDS_KMH", "identify_plant"]

DEFAULT_SPEEDS_KMH = (36.0, 72.0, 120.0)
DEFAULT_VALIDATION_KMH = 90.0
DEFAULT_LIMIT_KMH = 72.0  # the ramp steer to the limit: a constant-speed ramp's usual 20 m/s
STEER_MAX = 0.5  # rad: the ramp's end where the vehicle's steering bound is not given
PILOT_ACCEL = 1.0  # m/s2 a neutral-steer car would reach in the pilot step
TARGET_ACCEL = 2.0  # m/s2 the multisine is scaled to: about 0.2 g, the tyres' linear range
NO_LAG_FRACTION = 0.05  # a lag below this fraction of T moves a sample by < 5 %: written as 0
Progress = Callable[[str], None]


def identify_plant(
    fmu: str | os.PathLike[str],
    mapping: str | os.PathLike[str] | None = None,
    interface: str = "auto",
    *,
    vehicle: MappingType[str, float] | None = None,
    parameters: MappingType[str, float] | None = None,
    speeds_kmh: Sequence[float] = DEFAULT_SPEEDS_KMH,
    validation_speed_kmh: float = DEFAULT_VALIDATION_KMH,
    T: float = 0.05,
    lateral_accel_mps2: float = TARGET_ACCEL,
    max_delay: int = 4,
    fit_inertia: bool | None = None,
    steering_bound_rad: float | None = None,
    limit_speed_kmh: float | None = DEFAULT_LIMIT_KMH,
    progress: Progress | None = None,
    on_test: Callable[[Recording], None] | None = None,
) -> IdentifiedModel:
    """Identify the controller's model of ``fmu`` driven through ``mapping``.

    ``vehicle``: known data (m kg, Iz kg m2, lf, lr m) that win over the FMU's;
    ``parameters``: FMU parameter values for the experiments; ``speeds_kmh``: fitting speeds
    (their range is the model's speed range of validity); ``T``: the controller's sample time
    (s), the delay is counted in it; ``lateral_accel_mps2``: the lateral acceleration the
    tests aim at (inside the tyres' linear range); ``max_delay``: largest delay tried (samples);
    ``fit_inertia``: fit Iz even when declared (None: only when not); ``steering_bound_rad``:
    the vehicle's steering range, recorded as the controller's bound (None: the controller's
    default, 10 deg; the FMU cannot tell it); ``limit_speed_kmh``: speed of the ramp steer to
    the limit (None: no limit test, linear tyres); ``progress`` gets a
    line per stage, ``on_test`` each test's :class:`Recording` as it is made. Raises
    :class:`cosim.common.errors.IdentificationError` with one line when the plant cannot be driven.
    """
    say = progress or (lambda _line: None)
    if steering_bound_rad is not None and not 0.0 < steering_bound_rad < math.pi / 2:
        raise IdentificationError(
            f"steering bound must be in (0, pi/2) rad, got {steering_bound_rad!r}"
        )
    speeds = _check_speeds(speeds_kmh, validation_speed_kmh)
    T = check_real("T (s)", T, positive=True, error=IdentificationError)
    max_delay = check_int("max_delay", max_delay, minimum=0, error=IdentificationError)
    accel = check_real("lateral acceleration (m/s2)", lateral_accel_mps2, positive=True,
                       error=IdentificationError)  # fmt: skip
    if steering_bound_rad is not None:
        check_real("steering bound (rad)", steering_bound_rad, positive=True,
                   error=IdentificationError)  # fmt: skip
    if limit_speed_kmh is not None:
        check_real("limit speed (km/h)", limit_speed_kmh, positive=True, error=IdentificationError)
    parameters = dict(parameters or {})
    started = time.perf_counter()
    plant = open_plant(fmu, mapping, interface=interface)
    try:
        data = resolve_vehicle_data(plant, parameters, vehicle)
        runner = ExperimentRunner(plant, parameters, T, on_test)
        fits, validation = _experiments(runner, data, speeds, validation_speed_kmh, accel, say)
        ramp = None
        if limit_speed_kmh is not None:
            say(f"limit test: ramp steer at {limit_speed_kmh:g} km/h")
            policy = RampToLimit(T, steering_bound_rad or STEER_MAX)
            speed = limit_speed_kmh / 3.6
            ramp = (runner.run("ramp steer", "limit", speed, policy, settled=False), policy)
        info = PlantInfo.of(fmu, mapping, plant.plant.interface, parameters)
    finally:
        plant.close()
    fit_iz = "Iz" not in data.values if fit_inertia is None else bool(fit_inertia)
    model = _fit(data, fits, validation, max_delay, fit_iz, say)
    if ramp is not None:
        model = _with_limit(model, fit_limit(*ramp, _model_params(model)))
    say(f"identified in {time.perf_counter() - started:.1f} s")
    return replace(model, plant=info, delta_max=steering_bound_rad)


def _check_speeds(speeds_kmh: Sequence[float], validation_kmh: float) -> list[float]:
    speeds = [check_real("speed (km/h)", v, positive=True, error=IdentificationError)
              for v in speeds_kmh]  # fmt: skip
    if not speeds:
        raise IdentificationError("at least one fitting speed is needed")
    check_real("validation speed (km/h)", validation_kmh, positive=True, error=IdentificationError)
    return sorted(set(speeds))


def _experiments(
    runner: ExperimentRunner, data: VehicleData, speeds_kmh: list[float],
    validation_kmh: float, accel: float, say: Progress,
) -> tuple[list[Recording], Recording]:  # fmt: skip
    """The fitting experiments at every speed and the validation experiment."""
    wheelbase = data.values["lf"] + data.values["lr"]
    T = runner.T
    fits, gains = [], []
    total = 2 * len(speeds_kmh) + 1
    for i, kmh in enumerate(speeds_kmh):
        v = kmh / 3.6
        say(f"test {2 * i + 1}/{total}: steering step at {kmh:g} km/h")
        pilot = min(PILOT_ACCEL, accel) * wheelbase / v**2
        step = runner.run("step", "fit", v, step_and_release(pilot, T))
        gains.append(_steady_gain(step, wheelbase))
        say(f"test {2 * i + 2}/{total}: multisine at {kmh:g} km/h")
        fits += [step, runner.run("multisine", "fit", v, multisine(accel / gains[-1], T))]
    gain = float(np.exp(np.interp(np.log(validation_kmh), np.log(speeds_kmh), np.log(gains))))
    say(f"test {total}/{total}: random steps at {validation_kmh:g} km/h (validation)")
    v = validation_kmh / 3.6
    validation = runner.run("random steps", "validation", v, random_steps(accel / gain, T))
    return fits, validation


def _steady_gain(step: Recording, wheelbase: float) -> float:
    """Lateral acceleration per rad of steering at the end of the step's hold (m/s2/rad); a
    plant reaching less than 1e-3 of a neutral-steer car's ``v^2 / L`` does not answer."""
    amplitude = float(step.steering[np.argmax(np.abs(step.steering))])
    end = int(np.flatnonzero(step.steering == amplitude)[-1]) + 1  # the last sample held
    gain = abs(float(step.channel("ay")[end]) / amplitude)
    if not gain > 1e-3 * step.speed_mps**2 / wheelbase:
        raise IdentificationError(
            f"{step.plant} does not answer the steering: {gain:.3g} m/s2 of lateral "
            f"acceleration per rad at {step.speed_kmh:g} km/h, where a car of wheelbase "
            f"{wheelbase:g} m gives about {step.speed_mps**2 / wheelbase:.3g} (is "
            "inputs.steering the road-wheel angle in rad, or its scale right?)"
        )
    return gain


def _guess(data: VehicleData) -> ModelParams:
    """A first guess: per-tyre stiffness 15 times the static tyre load per rad (the paper's
    Table 1 gives 17), Iz = m lf lr (a radius of gyration of sqrt(lf lr)), a 0.05 s lag."""
    m, lf, lr = data.values["m"], data.values["lf"], data.values["lr"]
    load = 9.81 * m / (2.0 * (lf + lr))  # N per tyre per m of the other axle's distance
    iz = data.values.get("Iz", m * lf * lr)
    return ModelParams(m=m, Iz=iz, Ccf=15 * load * lr, Ccr=15 * load * lf, lf=lf, lr=lr, tau=0.05)


def _fit(
    data: VehicleData, fits: list[Recording], validation: Recording, max_delay: int,
    fit_iz: bool, say: Progress,
) -> IdentifiedModel:  # fmt: skip
    """Fit, per-speed fits, validation errors: the model and its record."""
    free = ("Ccf", "Ccr", "tau") + (("Iz",) if fit_iz else ())
    limit = min(max_delay, max_delay_from_onset(fits))
    say(f"fitting {', '.join(free)} with a delay of 0..{limit} samples")
    best, by_delay = fit_delays(_guess(data), free, fits, limit)
    p = best.params
    per_speed = []
    for v in sorted({rec.speed_mps for rec in fits}):
        alone = fit(p, free, [rec for rec in fits if rec.speed_mps == v])
        per_speed.append(SpeedFit.of(round(3.6 * v, 6), alone))
    paper = VehicleParams()
    paper_params = ModelParams(paper.m, paper.Iz, paper.Ccf, paper.Ccr, paper.lf, paper.lr)
    checked = Validation.of(
        validation, channel_errors(p, validation), channel_errors(paper_params, validation)
    )
    sources = {**data.sources, **{name: "fitted" for name in free}}
    sources["delay_steps"] = f"fitted (0..{limit} samples tried)"
    lag = p.tau >= NO_LAG_FRACTION * fits[0].T
    if not lag:
        sources["tau"] = f"fitted: {p.tau:.2g} s, below T/20: no lag"
    return IdentifiedModel(
        vehicle=VehicleParams(m=p.m, Iz=p.Iz, Ccf=p.Ccf, Ccr=p.Ccr, lf=p.lf, lr=p.lr),
        actuator_tau=p.tau if lag else 0.0,
        delay_steps=p.delay,
        sample_time_s=fits[0].T,
        speed_min_kmh=min(s.speed_kmh for s in per_speed),
        speed_max_kmh=max(s.speed_kmh for s in per_speed),
        lateral_accel_max_mps2=max(rec.max_abs_ay for rec in fits),
        sources=sources,
        std={name: best.std[name] for name in free},
        residual_rms=best.rms,
        delay_residual_rms=tuple(f.rms for f in by_delay),
        at_bound=best.at_bound,
        per_speed=tuple(per_speed),
        validation=checked,
    )


def _model_params(model: IdentifiedModel) -> ModelParams:
    v = model.vehicle
    return ModelParams(v.m, v.Iz, v.Ccf, v.Ccr, v.lf, v.lr, model.actuator_tau, model.delay_steps)


def _with_limit(model: IdentifiedModel, found: LimitFit) -> IdentifiedModel:
    """``model`` with the friction coefficient and shape factor of the ramp steer."""
    where = f"ramp steer to the limit at {found.speed_kmh:g} km/h"
    peak = f"peak ay {found.peak_lateral_accel_mps2:.3g} m/s2"
    sources, std = dict(model.sources), dict(model.std)
    if math.isinf(found.mu):
        sources["mu"] = f"{where}: no peak up to {peak}; linear tyres"
    else:
        sources["mu"] = sources["tyre_shape"] = f"fitted: {where} ({peak})"
        std.update(found.std)
    record = LimitRecord("ramp steer", found.speed_kmh, found.peak_lateral_accel_mps2,
                         found.residual_rms, found.recovered)  # fmt: skip
    vehicle = replace(model.vehicle, mu=found.mu, tyre_shape=found.tyre_shape)
    # the saturating model predicts the tyres' force where the linear one over-predicts it,
    # which hid Euler's drift of the predicted path out of a turn: exact ZOH with them
    exact = None if math.isinf(found.mu) else "zoh"
    return replace(model, vehicle=vehicle, sources=sources, std=std, limit=record,
                   discretization=exact)  # fmt: skip
