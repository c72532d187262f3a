"""
The simulated probe driver without ROS: configuration in, one block of samples at a time.

:class:`SimCore` runs :class:`rotor_monitor.core.simulate.Simulator` continuously, block
by block, and returns what a pair of proximity probes and a keyphasor measure (the rows
of the probe stream), the rotor speed, and the model's exact ground truth of the block.
The speed follows the profile continuously: within each block it changes linearly from
the profile's value at the block's first sample to its value one block later, and the
integrator follows that ramp exactly (Ω is one of its states, with the unbalance's
tangential inertia), so a run-up does not knock a rolling rotor off the stick surface at
block boundaries (docs/model.md). Only a commanded step (:meth:`SimCore.reconfigure`)
changes the speed at once. An integration fault stops the blocks until the next
reconfiguration, which restarts the simulation from the initial state; time goes on.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import time
from typing import Callable, Collection, List, Optional

import numpy as np

from rotor_monitor.core.modes import Mode
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.interface.diagnostics import ERROR, fmt, OK, Status, WARN
from rotor_monitor.sim.params import PROFILE_PARAMS, SimConfig
from rotor_monitor.sim.probes import ProbeModel
from rotor_monitor.sim.speed import SpeedProfile
from rotor_monitor.sim.truth import ground_truth

#: How long a refused parameter change, or a block published behind the pacing schedule,
#: keeps the driver status at WARN [s of wall time].
WARN_HOLD_S = 5.0
#: Samples of the throwaway block that :meth:`SimCore.warm_up` simulates.
WARM_UP_SAMPLES = 64


@dataclass
class Block:
    """
    One simulated block, ready to publish.

    Attributes
    ----------
    stamp_ns : int
        Stamp of the first sample [ns].
    end_ns : int
        Stamp of the next block's first sample [ns].
    rows : numpy.ndarray
        (n × 4) rows of the probe stream: t_offset, X and Y readings, keyphasor phase;
        finite, phases wrapped.  A buffer the core reuses: valid until the next block.
    speed_rpm : float
        Rotor speed at the first sample [rpm].
    speed_rad_s : float
        The same in rad/s (``rotor_state.velocity``).
    regime : Regime
        Exact regime of the block interval.
    truth : list of str
        Ground-truth values in :data:`rotor_monitor.sim.truth.TRUTH_KEYS` order.
    sequence : int
        Index of the block since the start.

    """

    stamp_ns: int
    end_ns: int
    rows: np.ndarray
    speed_rpm: float
    speed_rad_s: float
    regime: Regime
    truth: List[str]
    sequence: int


class SimCore:
    """
    The sim's state and logic: profile, integrator, probes, truth, faults.

    Parameters
    ----------
    cfg : SimConfig
        Validated configuration.
    epoch_ns : int
        Stamp of the first sample [ns] (the system time at real time, else 0).
    log : callable, optional
        ``log(level, text)`` with a diagnostics level int (OK = info).
    clock : callable
        Monotonic wall clock [s] for the driver status (default ``time.monotonic``).

    """

    def __init__(self, cfg: SimConfig, epoch_ns: int = 0,
                 log: Optional[Callable[[int, str], None]] = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """Start the simulation at the profile's first speed from the initial state."""
        self.cfg = cfg
        self.epoch_ns = int(epoch_ns)
        self.log = log or (lambda level, text: None)
        self.clock = clock
        self.sample_index = 0
        self.sequence = 0
        self.done = False
        self.fault: Optional[str] = None
        self._restart = False
        self._t_offset = np.arange(cfg.block_size) * cfg.dt_s
        self._rows: Optional[np.ndarray] = None
        self.probes = ProbeModel(cfg)
        self.clipping = False  #: whether the last block had clipped readings
        self.profile = SpeedProfile(cfg, 0.0)
        self.speed_rpm = self.profile.rpm_at(0.0)
        self.sim = Simulator(cfg.rotor_params(self.speed_rpm), start=cfg.initial_whirl)
        self._params_rpm: Optional[float] = None
        self._params_cfg: Optional[SimConfig] = None
        self._omega_c = cfg.critical_speed()
        self.rejected: Optional[str] = None
        self._rejected_wall = -math.inf
        self.refusals = 0
        self.lag_events = 0
        self._lag_wall = -math.inf
        self._wall0 = clock()

    @staticmethod
    def warm_up(cfg: SimConfig) -> None:
        """
        Compile, or load from numba's cache, the JIT code that simulates a block.

        A throwaway core of the same configuration simulates one short block, so the
        state, the noise and the time base of the real core are untouched. The node calls
        it before it takes its time origin: a first start after an install compiles for
        tens of seconds, which must not count as time the stream has fallen behind.

        Parameters
        ----------
        cfg : SimConfig
            The node's configuration.

        """
        SimCore(cfg.replace(block_size=min(cfg.block_size, WARM_UP_SAMPLES),
                            duration_s=0.0)).next_block()

    # -- time ---------------------------------------------------------------------------
    @property
    def sim_time_s(self) -> float:
        """Return the simulated time of the next sample since the start [s]."""
        return self.sample_index * self.cfg.dt_s

    def stamp_ns(self, sample_index: int) -> int:
        """Stamp of a sample [ns]."""
        return self.epoch_ns + int(round(sample_index * 1e9 / self.cfg.sample_rate_hz))

    # -- configuration ------------------------------------------------------------------
    def reconfigure(self, cfg: SimConfig, names: Optional[Collection[str]] = None) -> None:
        """
        Apply a validated run-time change from the next block; the state continues.

        Parameters
        ----------
        cfg : SimConfig
            The new configuration; its start-up-only values equal the current ones.
        names : collection of str, optional
            The parameters the change set (default: those whose value differs).  Setting
            one of the speed profile's restarts the profile at the current time.

        """
        if names is None:
            names = {n for n, v in cfg.as_dict().items() if getattr(self.cfg, n) != v}
        self.cfg = cfg
        self._omega_c = cfg.critical_speed()
        if set(names) & PROFILE_PARAMS:
            self.profile = SpeedProfile(cfg, self.sim_time_s)
        if self.fault is not None:
            self._restart = True

    def note_lag(self) -> None:
        """Record that the pacing fell behind its schedule: WARN for a while, counted."""
        self.lag_events += 1
        self._lag_wall = self.clock()

    def note_refusal(self, reason: str) -> None:
        """Record a refused change: the driver status is WARN for a while and counts it."""
        self.rejected = reason
        self._rejected_wall = self.clock()
        self.refusals += 1

    # -- blocks -------------------------------------------------------------------------
    def next_block(self) -> Optional[Block]:
        """
        Simulate the next block.

        Returns
        -------
        Block or None
            None once ``duration_s`` is over, or while the integrator is stopped by a
            fault (:attr:`fault`); the first None of a fault logs it.

        """
        cfg = self.cfg
        if self.done:
            return None
        if self.fault is not None:
            if not self._restart:
                return None
            self.fault, self._restart = None, False
            rpm = self.profile.rpm_at(self.sim_time_s)
            self.sim = Simulator(cfg.rotor_params(rpm), start=cfg.initial_whirl)
            self.log(OK, 'simulation restarted from the initial state')
        n = cfg.block_size
        rpm = self.profile.rpm_at(self.sim_time_s)
        rpm_end = self.profile.rpm_at(self.sim_time_s + n * cfg.dt_s)
        try:
            if rpm != self._params_rpm or cfg is not self._params_cfg:
                params = cfg.rotor_params(rpm)
                cur = self.sim.params
                # The previous block ended on this speed up to round-off: no step then.
                same_speed = abs(params.omega - cur.omega) <= 1e-12 * max(1.0, cur.omega)
                if params.replace(omega=cur.omega) != cur or not same_speed:
                    self.sim.set_params(params)
                self._params_rpm, self._params_cfg = rpm, cfg
            omega_end = cfg.rotor_params(rpm_end).omega if rpm_end != rpm else None
            traj = self.sim.advance(n, cfg.dt_tau, omega_end=omega_end)
            self._params_rpm = rpm_end
            rows = self.probes.pack(traj.x, traj.y, traj.theta, self._t_offset, self._rows)
        except (ValueError, RuntimeError) as exc:
            # FilippovError is a RuntimeError; the driver stays up and reports it.
            self.fault = f'integration failed at t = {self.sim_time_s:.6g} s: {exc}'
            self.log(ERROR, self.fault + ' (a parameter change restarts it)')
            self._params_cfg = None
            return None
        self._rows = rows
        self._note_clipping()
        self.speed_rpm = rpm
        stamp = self.stamp_ns(self.sample_index)
        regime, truth = ground_truth(cfg, traj, self.sim.tau, rpm,
                                     self.sim.tau_rel_last_period, stamp, self.sequence,
                                     omega_c=self._omega_c)
        block = Block(stamp_ns=stamp, end_ns=self.stamp_ns(self.sample_index + n), rows=rows,
                      speed_rpm=rpm, speed_rad_s=rpm * 2.0 * math.pi / 60.0, regime=regime,
                      truth=truth, sequence=self.sequence)
        self.sample_index += n
        self.sequence += 1
        if cfg.duration_s > 0 and self.sim_time_s >= cfg.duration_s - 0.5 * cfg.dt_s:
            self.done = True
        return block

    def _note_clipping(self) -> None:
        # One log line when the probes leave their linear range and one when they return.
        clipping = bool(self.probes.clipped.any())
        if clipping != self.clipping:
            self.clipping = clipping
            self.log(ERROR if clipping else OK, self.clipping_text() if clipping else
                     'probes OK: readings back within the linear range')

    # -- status -------------------------------------------------------------------------
    def clipping_text(self) -> str:
        """Describe the last block's clipped readings (the probes' NOT OK)."""
        c = self.probes.clipped
        which = ' and '.join(f'{p} {int(n)}' for p, n in zip('XY', c) if n)
        return (f'probe NOT OK: readings beyond the linear range (±'
                f'{self.probes.limit_m * 1e3:.3g} mm of the set gap) clipped in the last '
                f'block ({which} of {self.cfg.block_size} samples)')

    def driver_status(self, name: str) -> Status:
        """
        Return the driver's own status: OK, WARN or ERROR (a fault, clipped probes).

        ERROR (the probe's NOT OK) while the last block has readings clipped at the end
        of the linear range (:class:`rotor_monitor.sim.probes.ProbeModel`); WARN for
        :data:`WARN_HOLD_S` after a refused parameter change or after the pacing fell
        behind its schedule (:meth:`note_lag`).
        """
        cfg = self.cfg
        now = self.clock()
        wall = now - self._wall0
        achieved = self.sim_time_s / wall if wall > 0 else math.nan
        level, message = OK, 'simulating'
        clipped = self.probes.clipped
        if self.fault is not None:
            level, message = ERROR, self.fault
        elif clipped.any():
            # A driver's NOT OK: the reading left the probe's linear range and is no
            # longer the shaft's position (a monitor bypasses its alarms on it).
            level, message = ERROR, self.clipping_text()
        elif now - self._rejected_wall < WARN_HOLD_S:
            level, message = WARN, f'refused parameter change: {self.rejected}'
        elif now - self._lag_wall < WARN_HOLD_S:
            level, message = WARN, (f'cannot keep {cfg.rate_factor:g}x real time (achieved '
                                    f'{achieved:.3g}x, {self.lag_events} lag events): the '
                                    'stamps fall behind the schedule')
        values = [
            ('blocks', str(self.sequence)),
            ('sim_time_s', fmt(self.sim_time_s)),
            ('speed_rpm', fmt(self.speed_rpm)),
            ('profile', cfg.profile),
            ('rate_factor', fmt(cfg.rate_factor)),
            ('achieved_rate_factor', fmt(achieved)),
            ('lag_events', str(self.lag_events)),
            ('refused_changes', str(self.refusals)),
            ('last_refusal', self.rejected or ''),
            ('sample_rate_hz', fmt(cfg.sample_rate_hz)),
            ('block_size', str(cfg.block_size)),
            ('mode', Mode(self.sim.mode).name.lower()),
            ('probes_ok', 'false' if clipped.any() else 'true'),
            ('clipped_samples_x', str(int(clipped[0]))),
            ('clipped_samples_y', str(int(clipped[1]))),
            ('probe_linear_range_m', fmt(cfg.probe_linear_range_m)),
        ]
        return Status(level, name, message, cfg.machine_name, values)
