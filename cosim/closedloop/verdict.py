"""When a run counts as completed, and which settings are refused before it starts.

"Completed" means the car followed the path to its end (or for the run's duration). A run
fails, and ends there, when

* the CG goes beyond the track's edges at any time (a path file with ``width_left`` /
  ``width_right``; judged over the whole run, which goes on meanwhile, so that the time and
  the distance off track are measured: "left the track: ...");
* the cross-track error leaves its corridor, ``|e_lat| > max_lateral_error`` (default 2 m:
  the car is out of its lane), or the yaw error leaves ``|psi - psi_ref| > max_yaw_error``
  (default 0.5 rad, 29 deg: the car points away from the path); both are scenario settings
  (``[limits]``) and the reason starts with "diverged". It ends with how the car left:
  "(spun: ...)" when the slip angle of its rear tyres, ``atan((lr r - vy) / vx)``, is above
  :data:`SPUN_REAR_SLIP` (the rear let go: the car turned away from where it was going),
  else "(ran wide: ...)" (it went where it pointed: the front tyres or the steering gave too
  little); both give the body sideslip ``atan(vy / vx)`` and the rear slip angle;
* the speed stays far from its target: ``|vx - v_target| > max(2 m/s, 0.25 v_target)`` for
  5 s on end (only where the master controls the speed, i.e. the plant has a longitudinal
  input);
* the road-wheel angle the plant reports (``delta_wheel``, where mapped) stays below a
  quarter of the applied command, the command above 1 deg, for 2 s on end: the steering does
  not arrive;
* the path end is not reached within the time limit.

Settings that cannot be meant are refused up front with a one-line :class:`ScenarioError`: a
speed outside 5-250 km/h (the plant models are not meant for standstill, and no passenger
car drives faster), and a steering delay (the master's or the controller's) as long as the
run itself. Np above :data:`controller.config.MAX_NP` is refused by the controller's settings.
"""

from __future__ import annotations

import math

from cosim.closedloop.held import Held
from cosim.common.errors import ScenarioError

MIN_SPEED_KMH = 5.0
MAX_SPEED_KMH = 250.0
DEFAULT_MAX_LATERAL_ERROR = 2.0  # m
DEFAULT_MAX_YAW_ERROR = 0.5  # rad
SPEED_ERROR_FRACTION = 0.25  # of the target speed
SPEED_ERROR_FLOOR = 2.0  # m/s
SPEED_ERROR_TIME = 5.0  # s
STEERING_SHORT_FRACTION = 0.25  # of the applied command
STEERING_MIN_COMMAND = math.radians(1.0)  # rad
STEERING_SHORT_TIME = 2.0  # s
SPUN_REAR_SLIP = 0.2  # rad (11.5 deg): about twice the default car's rear slip at its limit


def check_speed_setting(speed_kmh: float, what: str = "speed") -> None:
    """A target speed the loop can be meant to drive, else a one-line error naming it."""
    if not MIN_SPEED_KMH <= speed_kmh <= MAX_SPEED_KMH:
        why = "not meant for standstill" if speed_kmh < MIN_SPEED_KMH else "passenger cars"
        raise ScenarioError(
            f"{what} {speed_kmh:g} km/h is outside {MIN_SPEED_KMH:g}-{MAX_SPEED_KMH:g} km/h, the "
            f"speeds the closed loop drives (its vehicle models are {why})"
        )


def check_delays(steering_delay_steps: int, delay_steps: int, steps: int, T: float) -> None:
    """Delays shorter than the run (``steps`` samples of ``T`` s), else a one-line error."""
    for name, value in (("steering_delay_steps", steering_delay_steps),
                        ("controller delay_steps", delay_steps)):  # fmt: skip
        if value >= steps:
            raise ScenarioError(
                f"{name} = {value} samples ({value * T:g} s) is not shorter than the run "
                f"({steps} samples of {T:g} s): no command would ever reach the plant"
            )


def lateral_message(t: float, lateral: float, bound: float, slip: tuple[float, float]) -> str:
    """The reason of a run whose cross-track error ``lateral`` (m) passed ``bound``; ``slip``:
    the body sideslip and the rear slip angle (rad)."""
    return (
        f"diverged: |lateral error| {abs(lateral):.2f} m > {bound:g} m at t = {t:.2f} s "
        f"{how_it_left(*slip)}"
    )


def off_track_message(time_s: float, distance_m: float, s_m: float, side: str) -> str:
    """The reason of a run whose CG went beyond the track's edges (a path file with widths)."""
    return (
        f"left the track: the CG was beyond an edge for {time_s:.2f} s over {distance_m:.1f} m "
        f"(closest to the {side} edge at s = {s_m:.1f} m)"
    )


def how_it_left(sideslip: float, rear_slip: float) -> str:
    """``(spun: ...)`` or ``(ran wide: ...)`` for a car leaving its corridor with the body
    sideslip and the rear tyres' slip angle given (rad)."""
    how = "spun" if abs(rear_slip) > SPUN_REAR_SLIP else "ran wide"
    return (
        f"({how}: sideslip {math.degrees(abs(sideslip)):.1f} deg, rear slip "
        f"{math.degrees(abs(rear_slip)):.1f} deg)"
    )


class Verdict:
    """The running checks of one run; each returns the reason the run fails, or ``None``.
    (The lateral corridor is the per-sample controller's supervision: :func:`lateral_message`;
    the track's edges are judged over the whole run: :func:`off_track_message`.)"""

    def __init__(self, max_yaw_error: float) -> None:
        self.max_yaw = max_yaw_error
        self._speed_off = Held(SPEED_ERROR_TIME)
        self._steering_short = Held(STEERING_SHORT_TIME)

    def yaw(self, t: float, yaw_error: float, slip: tuple[float, float]) -> str | None:
        """The yaw error (rad) against its corridor; ``slip`` (the body sideslip and the rear
        slip angle, rad) tells how it was left."""
        if abs(yaw_error) <= self.max_yaw:
            return None
        return (
            f"diverged: |yaw error| {math.degrees(abs(yaw_error)):.1f} deg > "
            f"{math.degrees(self.max_yaw):.1f} deg at t = {t:.2f} s {how_it_left(*slip)}"
        )

    def speed(self, t: float, vx: float, v_target: float) -> str | None:
        """``vx`` against ``v_target`` (m/s), for a plant whose speed the master controls."""
        allowed = max(SPEED_ERROR_FLOOR, SPEED_ERROR_FRACTION * v_target)
        if not self._speed_off.update(t, abs(vx - v_target) > allowed):
            return None
        side = "below" if vx < v_target else "above"
        return (
            f"failed: speed {3.6 * vx:.1f} km/h stayed {3.6 * abs(vx - v_target):.1f} km/h "
            f"{side} the target {3.6 * v_target:.1f} km/h for {SPEED_ERROR_TIME:g} s at "
            f"t = {t:.2f} s"
        )

    def steering(self, t: float, applied: float, wheel: float) -> str | None:
        """The measured road-wheel angle against the command applied (rad)."""
        command = abs(applied)
        short = command > STEERING_MIN_COMMAND and abs(wheel) < STEERING_SHORT_FRACTION * command
        if not self._steering_short.update(t, short):
            return None
        return (
            f"failed: the road-wheel angle stayed below {STEERING_SHORT_FRACTION:.0%} of the "
            f"steering command for {STEERING_SHORT_TIME:g} s at t = {t:.2f} s "
            f"({math.degrees(wheel):.2f} deg for {math.degrees(applied):.2f} deg): the steering "
            "does not reach the plant"
        )
