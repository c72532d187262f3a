"""The rotor speed of the sim as a function of simulated time: constant or a ramp."""

from __future__ import annotations

import math

from rotor_monitor.sim.params import SimConfig


class SpeedProfile:
    """
    Rotor speed as a function of simulated time.

    Parameters
    ----------
    cfg : SimConfig
        Profile kind and speeds.
    t0_s : float
        Simulated time at which the profile starts (a ramp starts at ramp_start_rpm then).

    Notes
    -----
    A ramp moves linearly from ``ramp_start_rpm`` towards ``ramp_end_rpm`` at
    ``ramp_rate_rpm_per_s`` (run-up or coast-down, by the sign of end − start) and then
    holds ``ramp_end_rpm``.

    """

    def __init__(self, cfg: SimConfig, t0_s: float = 0.0) -> None:
        """Freeze the profile's values at its start time."""
        self.kind = cfg.profile
        self.t0_s = float(t0_s)
        self.speed_rpm = cfg.speed_rpm
        self.start_rpm = cfg.ramp_start_rpm
        self.end_rpm = cfg.ramp_end_rpm
        self.rate = cfg.ramp_rate_rpm_per_s

    def rpm_at(self, t_s: float) -> float:
        """Return the speed [rpm] at simulated time ``t_s``."""
        if self.kind == 'constant':
            return self.speed_rpm
        elapsed = max(t_s - self.t0_s, 0.0)
        span = self.end_rpm - self.start_rpm
        if abs(span) <= self.rate * elapsed:
            return self.end_rpm
        return self.start_rpm + math.copysign(self.rate * elapsed, span)

    def ramp_end_s(self) -> float:
        """Return the simulated time at which a ramp reaches its end speed (t0 if constant)."""
        if self.kind == 'constant':
            return self.t0_s
        return self.t0_s + abs(self.end_rpm - self.start_rpm) / self.rate
