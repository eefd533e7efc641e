"""The controller of a closed loop, one call a sample: from the measured vehicle state to the
steering and longitudinal commands and the monitoring record (:mod:`controller.sample_record`).

Each sample: project the CG onto the path (progress, cross-track error) near the last
progress, sample the reference point, yaw error; stop if the supervision says so; else step
the MPC (the band of a horizon schedule by the measured speed), then the speed loop on the
target speed at the progress.

:func:`sample_controller` gives the C controller (:class:`~controller.native_controller.
NativeController`, one foreign call a sample) where the native step is used (kernel native or
auto with DAQP), else :class:`PythonSampleController`, the reference the C one is tested
against (NumPy kernel, or OSQP).
"""

from __future__ import annotations

import numpy as np

from controller import sample_record as sr
from controller.config import MPCConfig
from controller.grip_speed import target_speed
from controller.horizon_schedule import HorizonSchedule, ScheduledMPC, Switch
from controller.mpc import LTVMPC
from controller.mpc_result import MPCStep
from controller.native_controller import NativeController, uses_native_step
from controller.paths import ReferencePath, wrap_angle
from controller.speed import SpeedController
from controller.speed_profile import SpeedProfile

__all__ = ["PythonSampleController", "SampleController", "sample_controller"]


class PythonSampleController:
    """The per-sample controller in Python (:class:`LTVMPC` or :class:`ScheduledMPC`,
    :class:`SpeedController`).

    Args:
        config: MPC settings (each band's (Np, Nc) replace its own with a schedule).
        path, speed: reference path and target speed along it [m/s] (capped by the
            model's grip where its tyres saturate: :mod:`controller.grip_speed`).
        speed_controller: the speed loop, or ``None`` (longitudinal command 0).
        schedule: horizons by speed, or ``None``.
        s_start: progress at the start [m], the hint of the first projection.
        supervision: when a sample commands nothing new.
        measured_wheel: the samples give the measured road-wheel angle.
    """

    def __init__(
        self,
        config: MPCConfig,
        path: ReferencePath,
        speed: SpeedProfile,
        speed_controller: SpeedController | None,
        schedule: HorizonSchedule | None = None,
        *,
        s_start: float,
        supervision: sr.Supervision = sr.NO_STOPS,
        measured_wheel: bool = False,
    ) -> None:
        self.config, self.path = config, path
        self.speed = speed = target_speed(speed, path, config.vehicle, speed_controller)
        self.mpc = LTVMPC(config) if schedule is None else ScheduledMPC(config, schedule)
        self.schedule, self.supervision = schedule, supervision
        self._command = speed_controller.command if speed_controller is not None else None
        self._measured_wheel = measured_wheel
        self._s = float(s_start)
        self._constant = speed(s_start) if speed.is_constant else None
        self._last = (0.0, 0.0)  # the commands of the last step
        self.status = ""

    @property
    def failures(self) -> int:
        return self.mpc.failures

    @property
    def inaccurate(self) -> int:
        return self.mpc.inaccurate

    @property
    def switches(self) -> list[Switch]:
        return self.mpc.switches if self.schedule is not None else []

    def step(self, outputs: np.ndarray, delta_wheel: float | None, final: bool) -> list[float]:
        """One sample from ``outputs`` (:data:`~controller.sample_record.INPUTS` first, more
        may follow) and the measured wheel angle [rad] (read if ``measured_wheel``);
        ``final``: track only. Returns the record."""
        X, Y, psi, vx, vy, r = outputs[:6].tolist()
        rec = [float("nan")] * len(sr.RECORD_FIELDS)
        proj = self.path.project(X, Y, self._s)
        self._s = s = proj.s
        x_ref, y_ref, psi_ref, _ = self.path.sample_table(np.array([s]))[0].tolist()
        rec[sr.TRACKING] = (s, x_ref, y_ref, psi_ref, proj.lateral_error, wrap_angle(psi - psi_ref))
        stop = self.supervision.stop(proj.lateral_error, s, final, vx, self.config.v_min)
        rec[sr.STOP] = stop
        if stop != sr.STEPPED:
            rec[sr.COMMANDS] = self._last
            return rec
        wheel = delta_wheel if self._measured_wheel else None
        state = np.array([vy, vx, psi, r, Y, X])
        step, horizons = self._steer(state, s, wheel, rec)
        if self._constant is None:
            v_target, a_target = self.speed(s), self.speed.slope(s) * vx
        else:
            v_target, a_target = self._constant, 0.0
        command = self._command(vx, v_target, a_target) if self._command else 0.0
        self._last = rec[sr.COMMANDS] = (step.delta, command)
        rec[sr.V_TARGET] = v_target
        rec[sr.QP] = (step.slack, step.saturated, step.solved, step.iterations,
                      1e3 * step.solve_time_s, 1e3 * step.step_time_s)  # fmt: skip
        rec[sr.HORIZONS] = horizons
        self.status = step.status
        return rec

    def _steer(
        self, state: np.ndarray, s: float, wheel: float | None, rec: list[float]
    ) -> tuple[MPCStep, tuple[int, int]]:
        """The MPC step (of the schedule's band) and the horizons it used."""
        if self.schedule is None:
            step = self.mpc.step(state, self.path, s, delta_wheel=wheel)
            return step, (self.config.np, self.config.nc)
        switches = len(self.mpc.switches)
        step = self.mpc.step(state, self.path, s, delta_wheel=wheel)
        rec[sr.SWITCHED] = float(len(self.mpc.switches) > switches)
        rec[sr.SPEED_KMH] = speed_kmh = 3.6 * float(state[1])
        rec[sr.OUTSIDE] = float(self.schedule.containing(speed_kmh) is None)
        return step, self.mpc.horizons


SampleController = NativeController | PythonSampleController
"""Either per-sample controller (the same arguments, :meth:`step`, ``status``, ``failures``,
``inaccurate``, ``switches`` and ``config``)."""


def sample_controller(
    config: MPCConfig,
    path: ReferencePath,
    speed: SpeedProfile,
    speed_controller: SpeedController | None,
    schedule: HorizonSchedule | None = None,
    **options: object,
) -> SampleController:
    """The C controller where ``config`` uses the native step, else the Python one; the
    arguments as :class:`PythonSampleController`'s."""
    kind = NativeController if uses_native_step(config) else PythonSampleController
    return kind(config, path, speed, speed_controller, schedule, **options)
