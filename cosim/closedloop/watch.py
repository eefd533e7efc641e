"""Signs that the controller is losing the car, noticed while it still holds it.

Three signs, each reported once per run with its likely cause and the remedy (and, at the
start, a note when the controller caps the target speed by the grip of its tyres):

* **growing oscillation**, of the cross-track error (half-waves of 0.15-4 s, each of the last
  four peaks 1.15-3 times the one before, the last above 5 cm) or of the steering command
  about its own 0.5 s average (half-waves of 0.2-1 s, four peaks each 1.1-3 times the one
  before, the last above 0.05 deg; the earlier sign of the two). The ceiling of 3
  (:data:`MAX_GROWTH`; not on the first of the four steps, a mode's first swing out of the
  noise): a mode grows by about the same ratio every half-wave (at most 1.2-2.0 in the runs
  of the record below that were warned), where a manoeuvre's next bend or a corner after a
  straight makes the signal jump at its latest half-wave. The usual cause is a plant
  that responds later than the controller's model predicts (a steering lag or delay the model
  lacks);
* **sliding**: the body sideslip angle atan(vy / vx) above 0.1 rad (5.7 deg): the tyres are at
  their limit, the path asks for more than they give at this speed (or, after a growing
  oscillation, the oscillation has grown into a slide);
* **long saturation**: the steering command stays at its bound for 1.5 s on end: the path
  asks for more steering than the bound allows at this speed.

Measured on 52 closed loops (``benchmarks/run_watch_check.py``: the four manoeuvres at 36
and 54 km/h on both plants, and the lane change and the gentle sine of the speed sweep at
36-120 km/h, each with the calibrated and with the paper's controller): of the 8 that ended
early, 6 were warned 0.85-9.5 s before (the other two, the 54 km/h circle, left the corridor
1.05 s after the start); of the 44 that completed, one was warned: the paper's controller on
the sine at 60 km/h, whose oscillation grew until the path ended (0.29 m).
"""

from __future__ import annotations

import math

from controller.grip_speed import GRIP_FRACTION, deepest_cut
from controller.speed_profile import SpeedProfile
from controller.tyres import G
from cosim.closedloop.held import Held

SIDESLIP_MAX = 0.1  # rad
MAX_GROWTH = 3.0  # the most a growing swing's half-wave peak may be over the one before
SATURATION_TIME = 1.5  # s
STEERING_AVERAGE_TIME = 0.5  # s, the low-pass the steering swings about

OSCILLATION_REMEDY = (
    "the plant probably responds later than the controller's model predicts (a steering lag "
    "or delay it lacks): identify the plant (cosim identify) and run with --controller-model, "
    "or set --actuator-tau / --delay-steps"
)
SLIDING_REMEDY = (
    "the tyres are at their limit: the path asks for more than they give at this speed; lower "
    "the speed (a speed profile, cosim speed-profile)"
)
SATURATION_REMEDY = (
    "the path needs more steering than the bound allows at this speed: lower the speed (a "
    "speed profile, cosim speed-profile) or raise --steering-bound"
)


def grip_cap_note(original: SpeedProfile, capped: SpeedProfile, mu: float) -> str:
    """The console line of a run whose target speed the controller capped by its tyres'
    grip (controller/grip_speed.py): how far, and where most."""
    s, asked, driven = deepest_cut(original, capped)
    return (
        f"the target speed is capped by the grip of the controller's tyres "
        f"({GRIP_FRACTION:g} mu g = {GRIP_FRACTION * mu * G:.2f} m/s2 lateral, braking before "
        f"the corners): down to {3.6 * driven:.1f} km/h at s = {s:.0f} m, where the profile "
        f"asks {3.6 * asked:.1f} km/h"
    )


class GrowingSwing:
    """A signal swinging from side to side with growing peaks: ``count`` half-wave peaks in
    a row, each at least ``growth`` times the one before and, but for the first (a mode's
    first swing out of the noise), at most ``max_growth`` times; half-waves ``short``-``long``
    s apart, the last peak above ``min_peak``."""

    def __init__(
        self,
        *,
        min_peak: float,
        growth: float,
        short: float,
        long: float,
        count: int = 4,
        max_growth: float = math.inf,
    ) -> None:
        self.min_peak, self.growth, self.short, self.long = min_peak, growth, short, long
        self.count, self.max_growth = count, max_growth
        self._sign, self._peak, self._start = 0, 0.0, 0.0
        self.peaks: list[float] = []

    def update(self, t: float, value: float) -> bool:
        """Take the sample at ``t`` (s); whether the swing is growing now."""
        sign = (value > 0) - (value < 0)
        if sign == 0 or sign == self._sign:
            self._peak = max(self._peak, abs(value))
            return False
        if self._sign != 0:  # a half-wave ended here
            in_range = self.short <= t - self._start <= self.long
            self.peaks = [*self.peaks, self._peak][-(self.count + 1) :] if in_range else []
        self._sign, self._peak, self._start = sign, abs(value), t
        peaks = self.peaks
        return (
            len(peaks) > self.count
            and peaks[-1] >= self.min_peak
            and all(b >= self.growth * a for a, b in zip(peaks, peaks[1:], strict=False))
            and all(b <= self.max_growth * a for a, b in zip(peaks[1:], peaks[2:], strict=False))
        )


class Watch:
    """Fed every controller step; :meth:`update` returns each sign's warning the first time it
    shows."""

    def __init__(self, steering_bound_rad: float, T: float) -> None:
        self.bound = steering_bound_rad
        self._lateral = GrowingSwing(min_peak=0.05, growth=1.15, short=0.15, long=4.0,
                                     max_growth=MAX_GROWTH)  # fmt: skip
        self._steering = GrowingSwing(min_peak=math.radians(0.05), growth=1.1, short=0.2,
                                      long=1.0, max_growth=MAX_GROWTH)  # fmt: skip
        self._pole = math.exp(-T / STEERING_AVERAGE_TIME)
        self._average: float | None = None
        self._saturated = Held(SATURATION_TIME)
        self._warned: set[str] = set()

    def update(
        self, t: float, lateral: float, delta: float, sideslip: float, saturated: bool
    ) -> list[str]:
        """Take the sample at ``t`` (s): cross-track error (m), steering command (rad), body
        sideslip (rad), steering at its bound; the warnings new at this sample."""
        self._average = delta if self._average is None else (
            self._pole * self._average + (1.0 - self._pole) * delta
        )  # fmt: skip
        found = [
            self._oscillation(t, lateral, delta - self._average),
            self._sliding(t, sideslip),
            self._saturation(t, saturated),
        ]
        return [w for w in found if w is not None]

    def _oscillation(self, t: float, lateral: float, swing: float) -> str | None:
        lateral_grows = self._lateral.update(t, lateral)
        steering_grows = self._steering.update(t, swing)
        if lateral_grows:
            peaks = " -> ".join(f"{p:.3f}" for p in self._lateral.peaks)
            what = f"tracking oscillates with growing amplitude at t = {t:.2f} s (cross-track "
            return self._once("oscillation", f"{what}peaks {peaks} m): {OSCILLATION_REMEDY}")
        if steering_grows:
            peaks = " -> ".join(f"{math.degrees(p):.2f}" for p in self._steering.peaks)
            what = f"the steering oscillates with growing amplitude at t = {t:.2f} s (swings "
            return self._once("oscillation", f"{what}{peaks} deg): {OSCILLATION_REMEDY}")
        return None

    def _sliding(self, t: float, sideslip: float) -> str | None:
        if abs(sideslip) <= SIDESLIP_MAX:
            return None
        after_oscillation = "oscillation" in self._warned
        why = "the oscillation reported before has grown into it" if after_oscillation else (
            SLIDING_REMEDY
        )  # fmt: skip
        what = f"the car slides at t = {t:.2f} s (sideslip {math.degrees(sideslip):.1f} deg)"
        return self._once("sliding", f"{what}: {why}")

    def _once(self, sign: str, warning: str) -> str | None:
        if sign in self._warned:
            return None
        self._warned.add(sign)
        return warning

    def _saturation(self, t: float, saturated: bool) -> str | None:
        if not self._saturated.update(t, saturated):
            return None
        bound = f"{math.degrees(self.bound):.1f} deg"
        since = f"from t = {self._saturated.since:.2f} s"
        return self._once("saturation", f"steering at its bound ({bound}) for "
                          f"{SATURATION_TIME:g} s {since}: {SATURATION_REMEDY}")  # fmt: skip
