"""Longitudinal speed holding: a discrete PI controller with anti-windup.

The MPC steers; this controller holds the target speed through whatever longitudinal input
the plant declares:

* ``"acceleration"``: command ``a = kp e + ki sum(e T) + a_ff`` [m/s^2], ``e = v_target - v``;
* ``"torque"``: total wheel torque ``m a r_w`` [N m] (same PI law, scaled by mass and wheel
  radius);
* ``"speed"``: the target speed itself is passed through (the plant has its own speed loop).

Feed-forward (optional, off by default): resistance ``F = c_drag v^2 + c_roll m g`` is
compensated, ``a_ff = F / m``. Anti-windup by conditional integration: the integrator is
frozen while the output is saturated and the error would drive it further into saturation.
"""

from __future__ import annotations

import math

from controller.validation import check_real

__all__ = ["SPEED_MODES", "SpeedController"]

SPEED_MODES = ("torque", "acceleration", "speed")
_G = 9.81


class SpeedController:
    """PI speed controller producing the plant's longitudinal command.

    Args:
        mode: ``"torque"``, ``"acceleration"`` or ``"speed"``.
        T: sample time [s].
        kp: proportional gain [1/s] (acceleration per speed error).
        ki: integral gain [1/s^2].
        accel_limits: (min, max) commanded acceleration [m/s^2] incl. feed-forward; in torque
            mode the limits are ``m r_w`` times these.
        mass: vehicle mass [kg] (torque mode, feed-forward).
        wheel_radius: effective wheel radius [m] (torque mode).
        c_drag: aerodynamic coefficient ``0.5 rho Cd A`` [N s^2/m^2] for feed-forward.
        c_roll: rolling-resistance coefficient [-] for feed-forward.
        speed_limits: (min, max) of the passed-through speed in ``"speed"`` mode [m/s].
    """

    def __init__(
        self,
        mode: str = "torque",
        *,
        T: float = 0.05,
        kp: float = 1.0,
        ki: float = 0.2,
        accel_limits: tuple[float, float] = (-6.0, 3.0),
        mass: float = 1723.0,
        wheel_radius: float = 0.31,
        c_drag: float = 0.0,
        c_roll: float = 0.0,
        speed_limits: tuple[float, float] = (0.0, math.inf),
    ) -> None:
        if mode not in SPEED_MODES:
            raise ValueError(f"speed controller mode must be one of {SPEED_MODES}, got {mode!r}")
        _real("T", T, positive=True)
        _real("kp", kp)
        _real("ki", ki)
        _real("mass", mass, positive=True)
        _real("wheel_radius", wheel_radius, positive=True)
        _real("c_drag", c_drag)
        _real("c_roll", c_roll)
        self.accel_limits = _limits("accel_limits", accel_limits, allow_inf=False)
        self.speed_limits = _limits("speed_limits", speed_limits, allow_inf=True)
        self.mode = mode
        self.T, self.kp, self.ki = float(T), float(kp), float(ki)
        self.mass, self.wheel_radius = float(mass), float(wheel_radius)
        self.c_drag, self.c_roll = float(c_drag), float(c_roll)
        self.integral = 0.0
        self.saturated = False

    def reset(self) -> None:
        """Clear the integrator."""
        self.integral = 0.0
        self.saturated = False

    def feedforward_accel(self, v: float) -> float:
        """Acceleration that cancels drag and rolling resistance at speed ``v``."""
        force = self.c_drag * v * abs(v) + self.c_roll * self.mass * _G * math.copysign(1.0, v)
        return force / self.mass if (self.c_drag or self.c_roll) else 0.0

    def command(self, v: float, v_target: float, a_target: float = 0.0) -> float:
        """Longitudinal command for measured speed ``v`` and target ``v_target`` [m/s];
        ``a_target`` [m/s^2] is the target's own rate of change (feed-forward), e.g.
        ``v dv_target/ds`` along a speed profile."""
        v, v_target, a_target = float(v), float(v_target), float(a_target)
        if not (math.isfinite(v) and math.isfinite(v_target) and math.isfinite(a_target)):
            raise ValueError(
                f"speed, target and its rate must be finite, got v={v}, v_target={v_target}, "
                f"a_target={a_target}"
            )
        if self.mode == "speed":
            lo, hi = self.speed_limits
            out = min(max(v_target, lo), hi)
            self.saturated = out != v_target
            return out
        e = v_target - v
        trial = self.integral + e * self.T
        a_raw = self.kp * e + self.ki * trial + self.feedforward_accel(v) + a_target
        lo, hi = self.accel_limits
        a = min(max(a_raw, lo), hi)
        self.saturated = a != a_raw
        if not self.saturated or (a_raw > hi and e < 0) or (a_raw < lo and e > 0):
            self.integral = trial
        if self.mode == "acceleration":
            return a
        return a * self.mass * self.wheel_radius


def _real(name: str, value: object, *, positive: bool = False) -> None:
    check_real(f"SpeedController {name}", value, positive=positive, nonnegative=True)


def _limits(name: str, value: object, *, allow_inf: bool) -> tuple[float, float]:
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise ValueError(f"SpeedController {name} must be a (min, max) pair, got {value!r}")
    lo = check_real(f"SpeedController {name}[0]", value[0], allow_inf=True)
    hi = check_real(f"SpeedController {name}[1]", value[1], allow_inf=True)
    if math.isnan(lo) or math.isnan(hi) or not lo < hi:
        raise ValueError(f"SpeedController {name} needs min < max, got {value!r}")
    if not allow_inf and not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"SpeedController {name} must be finite, got {value!r}")
    return lo, hi
