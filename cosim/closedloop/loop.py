"""The per-step loop of a closed-loop run: measure, control, judge, advance.

Each communication step (the controller's sample time T): read the plant's canonical
outputs; the per-sample controller (:mod:`controller.sample_controller`: the C step, one
foreign call, or its Python reference) projects the CG onto the path, records progress,
reference and errors, and computes the steering angle and the longitudinal command, unless its
supervision ends the run (the end of the path or of a lap, the lateral corridor, a car too
slow); the verdict (:mod:`cosim.closedloop.verdict`) and the watch
(:mod:`cosim.closedloop.watch`) judge the sample; then the commands are applied (the steering
after the master's transport delay, if any) and the FMU steps. Ctrl-C ends the loop with the
rows recorded so far.

With ``coupling = "parallel"`` the plant's step from t gets the commands computed at t - T
(those at 0 for the first step): the order of a master that steps plant and controller side
by side and passes values between steps (libcosim's fixed-step algorithm), for comparisons
with such masters (docs/controller_fmu.md, "Timing").
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from controller import sample_record as sr
from controller.sample_controller import sample_controller
from cosim.closedloop import timeseries as ts
from cosim.closedloop.verdict import Verdict, lateral_message
from cosim.closedloop.watch import Watch, grip_cap_note
from cosim.common.errors import FMUError, ScenarioError
from cosim.plant import PlantTerminated
from cosim.plant.speed_hold import speed_controller

if TYPE_CHECKING:
    from collections.abc import Callable

    from controller import MPCConfig
    from controller.horizon_schedule import HorizonSchedule
    from controller.reference import Reference
    from controller.speed import SpeedController
    from cosim.closedloop.scenario import Scenario
    from cosim.plant import MappedPlant

PROGRESS_EVERY = 40  # steps between two progress reports
_VX, _VY, _R = (ts.INDEX[n] - ts.PLANT.start for n in ("vx", "vy", "r"))
if ts.OUTPUTS[: len(sr.INPUTS)] != sr.INPUTS:
    raise ImportError(f"the plant's outputs {ts.OUTPUTS} do not start with {sr.INPUTS}")


@dataclass
class Outcome:
    """What the loop hands back: rows filled, QP statuses, the controller, how the run
    ended and the warnings of the watch."""

    n_rows: int = 0
    statuses: list[str] = field(default_factory=list)
    controller: Any = None
    completed: bool = False
    reason: str = "time limit reached before the end of the path"
    interrupted: bool = False
    warnings: list[str] = field(default_factory=list)


class Loop:
    """One run's loop over a preallocated ``record`` (a row per sample, NaN-filled);
    ``progress`` is called now and then with the fraction of the run done, ``warn`` with each
    warning as it arises (the watch's, a speed outside every schedule band)."""

    def __init__(
        self, scenario: Scenario, config: MPCConfig, reference: Reference, plant: MappedPlant,
        schedule: HorizonSchedule | None, record: np.ndarray,
        progress: Callable[[float], None] | None = None,
        warn: Callable[[str], None] | None = None,
    ) -> None:  # fmt: skip
        self.scenario, self.config, self.reference, self.plant = scenario, config, reference, plant
        self.schedule, self.record = schedule, record
        self.outcome, self.progress, self.warn = Outcome(), progress, warn
        if reference.path.closed:
            self.outcome.reason = "time limit reached before the end of the lap"
        self.T, self.n_max = config.T, len(record) - 1
        self.verdict = Verdict(scenario.max_yaw_error)
        self.watch = Watch(config.delta_max, config.T)
        self.path = reference.path
        self.closed = reference.path.closed
        self.lap = scenario.duration is None and self.closed
        self.timed = scenario.duration is not None
        # the master delays the applied steering by whole samples (a real transport delay)
        self.in_flight = deque([0.0] * scenario.steering_delay_steps)
        extra = plant.extra_outputs
        self.wheel_index = extra.index("delta_wheel") if "delta_wheel" in extra else None
        self.wheel: float | None = None
        self.warned_band = False
        self.s_start = 0.0
        self.applied = 0.0  # the steering command the plant received last
        self.command = (0.0, 0.0)  # the commands the plant gets next
        self.parallel, self.held = scenario.coupling == "parallel", None

    def run(self) -> Outcome:
        """The loop from the plant's start to the end of the run (Ctrl-C: rows kept)."""
        try:
            y = self._start()
            for k in range(self.n_max + 1):
                if self._sample(k, y):
                    break
                if self.progress is not None and k % PROGRESS_EVERY == 0:
                    self.progress(self._fraction(k))
                try:
                    y = self._advance()
                except PlantTerminated as exc:
                    self.outcome.reason = f"plant requested termination at t = {exc.time:.6g} s"
                    break
                except FMUError as exc:
                    self.outcome.reason = f"plant failed: {exc}"
                    break
        except KeyboardInterrupt:
            self.outcome.reason, self.outcome.interrupted = "interrupted", True
        finally:
            getattr(self.outcome.controller, "close", lambda: None)()  # an FMU's instance
        return self.outcome

    def _start(self) -> np.ndarray:
        """Start the plant and build the per-sample controller from where it starts."""
        scenario, reference, plant = self.scenario, self.reference, self.plant
        v0, speed_loop = reference.speed(reference.start_s), self._speed_loop()
        # the inputs at the start time, set before initialisation (as FMPy does): straight
        # ahead, and the speed loop's command at the target speed
        first = (0.0, speed_loop.command(v0, v0) if speed_loop is not None else None)
        y = reference.to_path_frame(plant.start(v0, scenario.plant_parameters, inputs=first))
        self._read_wheel()
        self.s_start = s_start = self.path.project(y[0], y[1], None).s
        length = self.path.length
        span = length if self.lap else (math.inf if self.closed else length - 1e-6)
        supervision = sr.Supervision(scenario.max_lateral_error, s_start if self.lap else 0.0,
                                     span)  # fmt: skip
        options = {"s_start": s_start, "supervision": supervision,
                   "measured_wheel": self.wheel_index is not None}  # fmt: skip
        if scenario.controller_fmu is not None:
            from cosim.controller_fmu.sample import FMUController

            self.ctrl = FMUController(scenario.controller_fmu, self.config, reference, **options)
        else:
            self.ctrl = sample_controller(self.config, self.path, reference.speed, speed_loop,
                                          self.schedule, **options)  # fmt: skip
        self.outcome.controller = self.ctrl
        if self.ctrl.speed is not reference.speed:
            self._warning(grip_cap_note(reference.speed, self.ctrl.speed, self.config.vehicle.mu))
        return y

    def _speed_loop(self) -> SpeedController | None:
        """The PI speed loop in the plant's longitudinal unit, or ``None`` (not mapped)."""
        return speed_holder(self.plant, self.scenario, self.T)

    def _read_wheel(self) -> None:
        if self.wheel_index is not None:
            self.wheel = float(self.plant.read_extra()[self.wheel_index])

    def _sample(self, k: int, y: np.ndarray) -> bool:
        """Sample ``k``: measure, control, judge and record; whether the run ends here (the
        outcome then says why; a sample the verdict fails records no command)."""
        t, outcome = k * self.T, self.outcome
        wheel = () if self.wheel is None else (self.wheel,)
        if not all(map(math.isfinite, [*y.tolist(), *wheel])):
            outcome.reason = f"diverged: plant output is not finite at t = {t:.2f} s"
            return True
        outcome.n_rows = k + 1
        rec = self.ctrl.step(y, self.wheel, k == self.n_max)
        row = self.record[k]
        row[ts.TIME] = t
        row[ts.PLANT] = y
        row[ts.TRACKING] = rec[sr.TRACKING]
        if rec[sr.STOP]:
            self._stopped(rec, y, t)
            return True
        slip = self._slip(y)
        failed = self._judge(k, t, y, rec, slip)
        if failed is not None:
            outcome.reason = failed
            return True
        self._record(k, t, rec, slip[0])
        return False

    def _judge(
        self, k: int, t: float, y: np.ndarray, rec: list[float], slip: tuple[float, float]
    ) -> str | None:
        """The verdict on sample ``k`` (``slip``: body sideslip and rear slip angle, rad): the
        reason the run fails here, or ``None``."""
        verdict = self.verdict
        failed = verdict.yaw(t, rec[sr.YAW_ERROR], slip)
        if failed is None and self.wheel is not None and k > 0:
            failed = verdict.steering(t, self.applied, self.wheel)
        if failed is None and self.plant.has_longitudinal:
            failed = verdict.speed(t, float(y[_VX]), rec[sr.V_TARGET])
        return failed

    def _record(self, k: int, t: float, rec: list[float], sideslip: float) -> None:
        """The commands of sample ``k`` recorded and sent on their way; the watch told of
        them and of the body ``sideslip`` (rad)."""
        row = self.record[k]
        if self.schedule is not None and not self.warned_band and rec[sr.OUTSIDE]:
            self.warned_band = True
            self._warning(_outside(self.scenario.horizons, self.schedule, rec[sr.SPEED_KMH], t))
        row[ts.HORIZONS] = rec[sr.HORIZONS]
        row[ts.COMMANDS] = rec[sr.COMMANDS]
        self.command = rec[sr.COMMANDS]
        if self.parallel:  # the plant gets the previous sample's commands (the first: these)
            self.command, self.held = self.held or self.command, self.command
        row[ts.V_TARGET] = rec[sr.V_TARGET]
        row[ts.DELTA_WHEEL] = np.nan if self.wheel is None else self.wheel
        row[ts.QP] = rec[sr.QP]
        self.outcome.statuses.append(self.ctrl.status)
        self.in_flight.append(self.command[0])
        for warning in self.watch.update(t, rec[sr.LATERAL_ERROR], rec[sr.DELTA], sideslip,
                                         bool(rec[sr.SATURATED])):  # fmt: skip
            self._warning(warning)

    def _warning(self, warning: str) -> None:
        self.outcome.warnings.append(warning)
        if self.warn is not None:
            self.warn(warning)

    def _stopped(self, rec: list[float], y: np.ndarray, t: float) -> None:
        """How the run ended when the controller's supervision stopped it (``y``: the
        plant's outputs)."""
        stop, outcome, vx = int(rec[sr.STOP]), self.outcome, float(y[_VX])
        if stop == sr.OFF_PATH:
            bound = self.scenario.max_lateral_error
            outcome.reason = lateral_message(t, rec[sr.LATERAL_ERROR], bound, self._slip(y))
        elif stop == sr.END:  # of an open path, or one lap of a closed one
            outcome.completed = True
            outcome.reason = "completed one lap" if self.closed else "reached the end of the path"
        elif stop == sr.FINAL and self.timed:
            outcome.completed, outcome.reason = True, "run duration reached"
        elif stop == sr.TOO_SLOW:
            outcome.reason = (
                f"diverged: vx = {vx:.2f} m/s at t = {t:.2f} s (the vehicle spun or stopped)"
            )
        elif stop == sr.BAD_INPUT:
            outcome.reason = f"diverged: the controller refused its inputs at t = {t:.2f} s"

    def _slip(self, y: np.ndarray) -> tuple[float, float]:
        """Body sideslip and rear slip angle (rad, the controller model's lr) of ``y``."""
        vx, vy, r = float(y[_VX]), float(y[_VY]), float(y[_R])
        return math.atan2(vy, vx), math.atan2(self.config.vehicle.lr * r - vy, vx)

    def _fraction(self, k: int) -> float:
        """How much of the run is done: of the path (open path) or of the time (else)."""
        if self.timed:
            return k / max(self.n_max, 1)
        s = float(self.record[k, ts.INDEX["s"]]) - self.s_start
        return s / max(self.path.length - (0.0 if self.closed else self.s_start), 1e-9)

    def _advance(self) -> np.ndarray:
        """Apply the commands, step the plant by T, read its outputs."""
        plant = self.plant
        self.applied = self.in_flight.popleft()
        plant.apply(self.applied, self.command[1])
        plant.step(self.T)
        y = self.reference.to_path_frame(plant.read())
        self._read_wheel()
        return y


def speed_holder(plant: MappedPlant, scenario: Scenario, T: float) -> SpeedController | None:
    """The PI speed loop of a run at sample time ``T`` [s] in the plant's longitudinal unit,
    or ``None`` (no longitudinal input mapped)."""
    if not plant.has_longitudinal:
        return None
    try:
        return speed_controller(plant, scenario.plant_parameters, T, scenario.speed_control)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"speed_control: {exc}") from None


def _outside(file: str, schedule: HorizonSchedule, speed_kmh: float, t: float) -> str:
    """The first time the speed is in no band: the nearest one is used."""
    band = schedule.bands[schedule.nearest(speed_kmh)]
    return (
        f"speed {speed_kmh:.1f} km/h at t = {t:.2f} s is in no band of {file}; "
        f"using the nearest band ({band.label()}: Np {band.np}, Nc {band.nc})"
    )
