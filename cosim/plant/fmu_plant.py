"""Step an FMU (FMI 2.0 or 3.0, Model Exchange or Co-Simulation) at a fixed interval.

Initialisation follows the order of the FMI standard and of FMPy: instantiate, setup
experiment (FMI 2), set start values, enter and exit initialisation mode. Every value set is
read back afterwards; an FMU that changed or ignored one is refused by name.

Model Exchange runs CVode from FMPy between communication points, with the event handling of
FMPy's own loop: state events (event indicators and CVode's root finding), time events, step
events (``completedIntegratorStep``) and event iteration (``newDiscreteStates`` /
``updateDiscreteStates``). An input that changes at a communication point is a discontinuity
for the integrator, so the solver is re-initialised there (``CVodeReInit``); without it CVode
keeps its history across the jump and the results drift (see docs/plant.md). A discrete input
is set in event mode. Co-Simulation calls ``doStep``.
The CVode is by default the native integrator of :mod:`cosim.plant.native_cvode` (the FMU's C
right-hand side, no Python callback) where it can be built and handles the FMU, else FMPy's.

The object is built once and reused across runs: :meth:`FMUPlant.start` resets the instance,
applies start values and initialises it again. After a reset it checks that time and outputs
equal those of a fresh instance started with the same values; an FMU whose reset is
incomplete is re-instantiated for every later run instead (noted once in the log), so a
reused plant gives bit-identical results to a fresh one.

Every FMI call is wrapped: an FMU's error becomes one :class:`FMUError` line naming the FMI
function, the variables involved and the FMU.
"""

from __future__ import annotations

import ctypes
import logging
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.fmi2 import fmi2ValueReference
from fmpy.fmi3 import fmi3ValueReference
from fmpy.simulation import instantiate_fmu, settable_in_instantiated

from cosim.errors import FMUError
from cosim.plant.checks import FLOAT_TYPES, start_value_problem, unknown_variable
from cosim.plant.fmu_file import FMUFile, open_fmu
from cosim.plant.native_cvode import check_integrator, me_solver

logger = logging.getLogger(__name__)

REAL_TYPES = FLOAT_TYPES
MAX_EVENT_ITERATIONS = 1000
MAX_EVENTS_PER_STEP = 10_000


class _NoInput:
    """FMPy's CVode wrapper calls ``input.apply`` from its root function; we have none."""

    def apply(self, *args, **kwargs) -> None:
        return None


def _accessor(fmi3: bool, var_type: str) -> str:
    """FMPy's getter/setter suffix for a variable type ("Real", "Float32", "Int64", ...)."""
    if var_type == "Enumeration":
        return "Int64" if fmi3 else "Integer"
    return var_type


def _describe(names: Sequence[str], values: Sequence[Any]) -> str:
    """'steer = 0.01, torque = 50' for an error message."""
    return ", ".join(
        f"{n} = {v:.6g}" if isinstance(v, float) else f"{n} = {v!r}"
        for n, v in zip(names, values, strict=True)
    )


def _as_type(var_type: str, value: float) -> Any:
    """``value`` as the FMU will store it (Float32 rounding, whole numbers, booleans)."""
    if var_type == "Float32":
        return float(np.float32(value))
    if var_type in FLOAT_TYPES:
        return float(value)
    if var_type == "Boolean":
        return bool(value)
    return int(value)


class FMUPlant:
    """One FMU instance stepped by the master; variables are addressed by name."""

    def __init__(
        self,
        path: str | Path,
        *,
        interface: str = "auto",
        rtol: float = 1e-6,
        integrator: str = "auto",
        jacobian: str = "auto",
    ) -> None:
        self.file: FMUFile = open_fmu(path)
        # Model Exchange: "native" (C right-hand side), "python" (FMPy's) or "auto" (native if
        # it can be built and handles the FMU, else FMPy's); Jacobian from the FMU ("fmu"),
        # CVode ("cvode") or "auto" (the FMU's directional derivatives where it provides them)
        self.integrator, self.jacobian = check_integrator(integrator, jacobian)
        md = self.file.model_description
        self.fmi3 = md.fmiVersion.startswith("3.")
        self._prefix = "fmi3" if self.fmi3 else "fmi2"
        self.rtol = rtol
        self.variables = {v.name: v for v in md.modelVariables}
        self._by_vr = {v.valueReference: v for v in md.modelVariables if v.type in FLOAT_TYPES}
        self.time = 0.0
        self._solver = None
        self._next_event: float | None = None
        self._inputs_changed = False
        self._last_inputs: tuple | None = None
        self._plans: dict[tuple, list] = {}
        self._direct: dict[tuple, tuple | None] = {}
        self._first_samples: dict[tuple, np.ndarray] = {}
        self._reinstantiate = False
        self._used = False
        self._started = False
        self._closed = False
        try:
            self.interface = self.file.choose_interface(interface)
            self.fmu = self._instantiate()
        except FMUError:
            self.file.cleanup()
            raise

    @property
    def name(self) -> str:
        return self.file.model_description.modelName

    # -- names, value references, typed access -------------------------------------------

    def value_reference(self, name: str) -> int:
        """The value reference of a floating-point variable, or an error naming close matches."""
        var = self.variables.get(name)
        if var is None:
            raise FMUError(unknown_variable(name, self.variables, self.file.path.name))
        if var.type not in FLOAT_TYPES:
            types = " or ".join(FLOAT_TYPES[1:] if self.fmi3 else FLOAT_TYPES[:1])
            raise FMUError(
                f"variable {name!r} of {self.file.path.name} is {var.type}; signals must be {types}"
            )
        return var.valueReference

    def references(self, names: Iterable[str]) -> list[int]:
        """Value references of several real variables (errors as :meth:`value_reference`)."""
        return [self.value_reference(n) for n in names]

    def _plan(self, references: tuple) -> list:
        """Group value references by FMI type: [(suffix, discrete, vrs, positions, names)]."""
        plan = self._plans.get(references)
        if plan is None:
            groups: dict[tuple, tuple[list, list, list]] = {}
            for i, vr in enumerate(references):
                var = self._by_vr[vr]
                key = (_accessor(self.fmi3, var.type), var.variability == "discrete")
                vrs, positions, names = groups.setdefault(key, ([], [], []))
                vrs.append(vr)
                positions.append(i)
                names.append(var.name)
            plan = [(k[0], k[1], *g) for k, g in groups.items()]
            self._plans[references] = plan
        return plan

    def _direct_plan(self, references: tuple) -> tuple | None:
        """For references that are all continuous 64-bit floats (one FMI call, no event
        mode): ``(value references as a C array, count, names, get call, set call)``, so the
        per-step get and set call the FMI function without FMPy's per-call list conversions;
        ``None`` for any other mix (the general path)."""
        if references in self._direct:
            return self._direct[references]
        plan = self._plan(references)
        direct = None
        if len(plan) == 1 and plan[0][0] in ("Real", "Float64") and not plan[0][1]:
            _, _, vrs, _, names = plan[0]
            vr_type = fmi3ValueReference if self.fmi3 else fmi2ValueReference
            get_set = ("GetFloat64", "SetFloat64") if self.fmi3 else ("GetReal", "SetReal")
            calls = tuple(self._prefix + call for call in get_set)
            direct = ((vr_type * len(vrs))(*vrs), len(vrs), tuple(names), *calls)
        self._direct[references] = direct
        return direct

    def _failure(self, call: str, what: str, exc: Exception) -> FMUError:
        function = getattr(exc, "function", None) or call
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        detail = detail.replace(f"{function} failed with ", "").rstrip(".")
        where = f" for {what}" if what else ""
        return FMUError(
            f"{self.file.path.name}: {function} failed{where} at t = {self.time:.6g} s: {detail}"
        )

    def _fmi(self, call: str, function: Callable, *args: Any, what: str = "", **kw: Any) -> Any:
        """Call ``function``; any failure becomes one FMUError line naming ``call``."""
        try:
            return function(*args, **kw)
        except FMUError:
            raise
        except Exception as exc:
            raise self._failure(call, what, exc) from None

    def _set_typed(self, suffix: str, vrs: list, values: list, names: list) -> None:
        try:
            getattr(self.fmu, f"set{suffix}")(vrs, values)
        except FMUError:
            raise
        except Exception as exc:
            raise self._failure(
                f"{self._prefix}Set{suffix}", _describe(names, values), exc
            ) from None

    def _get_typed(self, suffix: str, vrs: list, names: Sequence[str]) -> list:
        try:
            return getattr(self.fmu, f"get{suffix}")(vrs)
        except FMUError:
            raise
        except Exception as exc:
            raise self._failure(f"{self._prefix}Get{suffix}", ", ".join(names), exc) from None

    def _set_named(self, values: Mapping[str, Any]) -> None:
        """Set start values of any supported type by name."""
        for name, value in values.items():
            var = self.variables[name]
            self._set_typed(_accessor(self.fmi3, var.type), [var.valueReference],
                            [_as_type(var.type, value)], [name])  # fmt: skip

    def read_named(self, names: Sequence[str]) -> list:
        """Current values of variables of any supported type by name (e.g. Int32 outputs)."""
        result = []
        for name in names:
            var = self.variables[name]
            result.append(
                self._get_typed(_accessor(self.fmi3, var.type), [var.valueReference], [name])[0]
            )
        return result

    # -- initialisation ------------------------------------------------------------------

    def _instantiate(self) -> Any:
        md = self.file.model_description
        fmi_type = "ModelExchange" if self.interface == "me" else "CoSimulation"
        cwd = os.getcwd()
        try:
            return instantiate_fmu(self.file.unzipdir, md, fmi_type=fmi_type)
        except Exception as exc:
            raise FMUError(
                f"{self.file.path.name}: cannot instantiate ({fmi_type}): {exc}".splitlines()[0]
            ) from None
        finally:
            os.chdir(cwd)  # FMPy changes into the binary's folder and stays there on failure

    def _new_instance(self) -> None:
        """Free the instance and create a fresh one from the same unpacked files."""
        self._close_solver()
        self._free()
        self._plans.clear()
        self._direct.clear()
        self.fmu = self._instantiate()

    def start(
        self,
        start_values: Mapping[str, float] | None = None,
        *,
        start_time: float = 0.0,
        stop_time: float | None = None,
    ) -> None:
        """(Re)initialise the instance with the given parameter and start values."""
        self._check_open()
        values = dict(start_values or {})
        for name, value in values.items():
            problem = start_value_problem(self.variables, name, value, self.file.path.name)
            if problem:
                raise FMUError(problem)
        key = (tuple(sorted(values.items())), start_time, stop_time)
        reference = self._first_samples.get(key)
        self._close_solver()  # it integrated the run that ends here
        if self._used and (self._reinstantiate or reference is None):
            self._new_instance()
        elif self._used:
            self._fmi(f"{self._prefix}Reset", self.fmu.reset)
        self._initialise(values, start_time, stop_time)
        sample = self._sample()
        if reference is None:
            self._first_samples[key] = sample
        elif not np.array_equal(sample, reference, equal_nan=True):
            if not self._reinstantiate:
                logger.warning(
                    "%s: after reset its time or outputs differ from a fresh instance's; "
                    "re-instantiating it for every run from now on",
                    self.file.path.name,
                )
            self._reinstantiate = True
            self._new_instance()
            self._initialise(values, start_time, stop_time)

    def _initialise(
        self, values: dict[str, float], start_time: float, stop_time: float | None
    ) -> None:
        """Setup experiment, start values, initialisation mode (FMPy's order), read-back."""
        fmu, p = self.fmu, self._prefix
        self._used = True
        self._started = False
        self._last_inputs = None
        self._next_event = None
        self.time = start_time
        early = {n: v for n, v in values.items() if settable_in_instantiated(self.variables[n])}
        late = {n: v for n, v in values.items() if n not in early}
        if self.fmi3:
            self._set_named(early)
            self._fmi(f"{p}EnterInitializationMode", fmu.enterInitializationMode,
                      startTime=start_time, stopTime=stop_time)  # fmt: skip
        else:
            self._fmi(f"{p}SetupExperiment", fmu.setupExperiment, startTime=start_time,
                      stopTime=stop_time)  # fmt: skip
            self._set_named(early)
            self._fmi(f"{p}EnterInitializationMode", fmu.enterInitializationMode)
        self._set_named(late)
        self._fmi(f"{p}ExitInitializationMode", fmu.exitInitializationMode)
        self._started = True
        self._check_applied(values)
        if self.interface == "me":
            self._enter_continuous_time()

    def _check_applied(self, values: Mapping[str, float]) -> None:
        """Every value set must read back as set (an FMU may silently drop start values)."""
        names = [n for n in values if self.variables[n].initial != "approx"]
        for name, read in zip(names, self.read_named(names), strict=True):
            asked = _as_type(self.variables[name].type, values[name])
            if read != asked and not math.isclose(read, asked, rel_tol=1e-9, abs_tol=1e-300):
                raise FMUError(
                    f"{self.file.path.name} did not apply the start value of {name!r}: asked "
                    f"{asked:g}, read {read:g} after initialisation"
                )

    def _sample(self) -> np.ndarray:
        """Time (when the FMU declares it) and every output, for the reset check."""
        md = self.file.model_description
        names = [
            v.name
            for v in md.modelVariables
            if v.causality == "output" and (v.type in FLOAT_TYPES or v.type == "Boolean"
                                            or v.type.startswith(("Int", "UInt", "Integer")))
        ]  # fmt: skip
        # the FMU's own clock matters in Co-Simulation only (in ME the master sets the time);
        # some exporters declare it with an invalid value reference (2**32 - 1)
        time = [
            v.name
            for v in md.modelVariables
            if v.causality == "independent" and self.interface == "cs"
            and v.valueReference != 2**32 - 1
        ]  # fmt: skip
        values = self.read_named(names)
        if time:
            try:
                values += self.read_named(time)
            except FMUError:
                pass  # an FMU need not let its independent variable be read
        return np.array(values, dtype=float)

    # -- Model Exchange ------------------------------------------------------------------

    def _enter_continuous_time(self) -> None:
        """After initialisation: event iteration, continuous-time mode, a new solver."""
        self._event_iteration(enter=False)
        self._close_solver()
        self._solver = self._fmi("CVodeInit", self._make_solver)
        self._inputs_changed = False

    def _close_solver(self) -> None:
        """Free the integrator before its instance is reset, re-instantiated or freed.

        The native solver holds the instance pointer and the function pointers of the loaded
        FMU library; it is closed explicitly here, never left to garbage collection."""
        solver, self._solver = self._solver, None
        close = getattr(solver, "close", None)
        if close is not None:
            close()

    def _make_solver(self) -> Any:
        from fmpy.sundials import CVodeSolver

        fmu = self.fmu
        md = self.file.model_description
        return me_solver(
            self.integrator,
            fmu,
            md,
            start_time=self.time,
            rtol=self.rtol,
            max_step=0.05,
            max_num_steps=5000,
            jacobian=self.jacobian,
        ) or CVodeSolver(
            nx=md.numberOfContinuousStates,
            nz=md.numberOfEventIndicators,
            get_x=fmu.getContinuousStates,
            set_x=fmu.setContinuousStates,
            get_dx=fmu.getContinuousStateDerivatives if self.fmi3 else fmu.getDerivatives,
            get_z=fmu.getEventIndicators,
            get_nominals=fmu.getNominalsOfContinuousStates,
            set_time=fmu.setTime,
            input=_NoInput(),
            startTime=self.time,
            maxStep=0.05,
            relativeTolerance=self.rtol,
            maxNumSteps=5000,
        )

    def _event_iteration(self, *, enter: bool = True, discrete: list | None = None) -> None:
        """Event mode: set discrete inputs, iterate the discrete states, back to continuous."""
        fmu, p = self.fmu, self._prefix
        if enter:
            self._fmi(f"{p}EnterEventMode", fmu.enterEventMode)
        for suffix, vrs, values, names in discrete or ():
            self._set_typed(suffix, vrs, values, names)
        name = f"{p}UpdateDiscreteStates" if self.fmi3 else f"{p}NewDiscreteStates"
        update = fmu.updateDiscreteStates if self.fmi3 else fmu.newDiscreteStates
        for _ in range(MAX_EVENT_ITERATIONS):
            needed, terminate, _, _, defined, next_time = self._fmi(name, update)
            if terminate:
                raise FMUError(f"{self.name} requested termination at t = {self.time:.6g} s")
            if not needed:
                break
        else:
            raise FMUError(
                f"{self.file.path.name}: event iteration did not converge in "
                f"{MAX_EVENT_ITERATIONS} rounds at t = {self.time:.6g} s"
            )
        self._next_event = float(next_time) if defined else None
        self._fmi(f"{p}EnterContinuousTimeMode", fmu.enterContinuousTimeMode)

    def _step_me(self, t_next: float) -> None:
        """Integrate to ``t_next`` with CVode, stopping at time, state and step events."""
        fmu, solver = self.fmu, self._solver
        if solver is None:
            raise FMUError(f"{self.file.path.name}: not initialised; call start() first")
        needs_completed = self.file.model_description.modelExchange.needsCompletedIntegratorStep
        tol = 1e-9 * max(1.0, abs(t_next))
        t = self.time
        if self._inputs_changed:
            fmu.setTime(t)
            solver.reset(t)
            self._inputs_changed = False
        for _ in range(MAX_EVENTS_PER_STEP):
            if self._next_event is not None and self._next_event <= t + tol:
                self._event_iteration()  # a time event due now
                solver.reset(t)
                continue
            t_stop = t_next
            if self._next_event is not None and self._next_event < t_next - tol:
                t_stop = self._next_event
            state_event, _, t = solver.step(t, t_stop)
            fmu.setTime(t)
            step_event = False
            if needs_completed:
                step_event, terminate = fmu.completedIntegratorStep()
                if terminate:
                    raise FMUError(f"{self.name} requested termination at t = {t:.6g} s")
            time_event = t_stop < t_next and t >= t_stop - tol
            if state_event or step_event or time_event:
                self.time = t
                self._event_iteration()
                solver.reset(t)
            if t >= t_next - tol:
                return
            if not (state_event or step_event or time_event):
                raise FMUError(f"{self.name}: CVode stopped at t = {t:.6g} s")
        raise FMUError(
            f"{self.file.path.name}: more than {MAX_EVENTS_PER_STEP} events between "
            f"t = {self.time:.6g} s and {t_next:.6g} s (chattering?)"
        )

    # -- stepping ------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise FMUError(f"{self.file.path.name}: the plant is closed")

    def set_inputs(self, references: Sequence[int], values: Sequence[float]) -> None:
        """Set inputs by value reference (resolve names once with :meth:`references`).

        Only a change of value marks the integrator for re-initialisation; in Model Exchange
        a changed discrete input is set in event mode."""
        self._check_open()
        key = (tuple(references), tuple(map(float, values)))
        if key == self._last_inputs:
            return
        direct = self._direct_plan(key[0])
        if direct is not None:
            self._set_direct(direct, key[1])
            self._last_inputs = key
            self._inputs_changed = True
            return
        discrete = []
        for suffix, is_discrete, vrs, positions, names in self._plan(key[0]):
            typed = [key[1][i] for i in positions]
            if is_discrete and self.interface == "me" and self._started:
                discrete.append((suffix, vrs, typed, names))
            else:
                self._set_typed(suffix, vrs, typed, names)
        if discrete:
            self._event_iteration(discrete=discrete)
        self._last_inputs = key
        self._inputs_changed = True

    def _set_direct(self, direct: tuple, values: tuple[float, ...]) -> None:
        vrs, n, names, _, call = direct
        fmu = self.fmu
        try:
            if self.fmi3:
                fmu.fmi3SetFloat64(fmu.component, vrs, n, (ctypes.c_double * n)(*values), n)
            else:
                fmu.fmi2SetReal(fmu.component, vrs, n, (ctypes.c_double * n)(*values))
        except Exception as exc:
            raise self._failure(call, _describe(names, values), exc) from None

    def _get_direct(self, direct: tuple) -> np.ndarray:
        vrs, n, names, call, _ = direct
        fmu, values = self.fmu, (ctypes.c_double * n)()
        try:
            if self.fmi3:
                fmu.fmi3GetFloat64(fmu.component, vrs, n, values, n)
            else:
                fmu.fmi2GetReal(fmu.component, vrs, n, values)
        except Exception as exc:
            raise self._failure(call, ", ".join(names), exc) from None
        return np.frombuffer(values)

    def get(self, references: Sequence[int]) -> np.ndarray:
        """Current values of real variables by value reference."""
        self._check_open()
        references = tuple(references)
        direct = self._direct_plan(references)
        if direct is not None:
            return self._get_direct(direct)
        plan = self._plan(references)
        if len(plan) == 1:
            suffix, _, vrs, _, names = plan[0]
            return np.asarray(self._get_typed(suffix, vrs, names), dtype=float)
        out = np.empty(len(references))
        for suffix, _, vrs, positions, names in plan:
            out[positions] = self._get_typed(suffix, vrs, names)
        return out

    def step(self, dt: float) -> None:
        """Advance by one communication interval ``dt``."""
        self._check_open()
        t_next = self.time + dt
        try:
            if self.interface == "cs":
                result = self.fmu.doStep(
                    currentCommunicationPoint=self.time, communicationStepSize=dt
                )
                if self.fmi3 and result[1]:
                    raise FMUError(f"{self.name} requested termination at t = {self.time:.4g} s")
            else:
                self._step_me(t_next)
        except FMUError:
            raise
        except Exception as exc:
            call = f"{self._prefix}DoStep" if self.interface == "cs" else "CVode"
            raise self._failure(call, "", exc) from None
        self.time = t_next

    def _free(self) -> None:
        try:
            if self._started:
                self.fmu.terminate()
            self.fmu.freeInstance()
        except Exception:
            pass
        self._started = False

    def close(self) -> None:
        """Free the instance and remove the extracted files (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        self._close_solver()
        self._free()
        self.file.cleanup()

    def __enter__(self) -> FMUPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
