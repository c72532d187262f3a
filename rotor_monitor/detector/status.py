"""
The detector's status per machine: level, message and key/values (ROS-free).

:class:`StatusBuilder` turns window reports (:mod:`rotor_monitor.detector.report`),
active input faults (:mod:`rotor_monitor.detector.faults`) and the stream's age into a
:class:`rotor_monitor.interface.diagnostics.Status`.

Levels of the regimes
---------------------
========================================  ====================================================
regime                                    level
========================================  ====================================================
no_contact                                OK
intermittent_rub, forward_rub,            WARN (rub)
backward_slip, continuous_crossing
stick_slip                                WARN (stick–slip)
pure_rolling                              WARN, then ERROR ("sustained dry whip") once it
                                          lasts ``dry_whip_windows`` consecutive windows
undetermined                              WARN (the reason is in the message)
========================================  ====================================================

The orbit-size setpoints (``orbit_alert_ratio``, ``orbit_danger_ratio``: the largest orbit
radius of the window over the clearance) raise the level as machinery protection does:
at or above Alert at least WARN, at or above Danger ERROR; the message says so.

Input faults (:class:`FaultTracker`) raise the level to their own (WARN for stream timing,
ERROR for unusable data) for ``hold_s`` after their last occurrence; the level is the
higher of the machine's and the fault's, and the message names both. A window restart
forced by an input fault (a gap, a step back, a refused window) or by a run-time parameter
change keeps the last verdict (:meth:`StatusBuilder.hold`): a gap in the data, or new
settings, are no evidence that a dry whip stopped.  Before the first window there is no
verdict: the level is STALE (or that of an active input fault).  A stream without blocks
for ``stale_timeout_s`` is STALE.
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Sequence, Tuple

from rotor_monitor.core.regimes import Regime
from rotor_monitor.detector.faults import FaultRecord
from rotor_monitor.detector.report import WindowReport
from rotor_monitor.interface.diagnostics import ERROR, fmt, OK, STALE, Status, WARN

#: Consecutive windows whose 1X orbit precesses backward before the probe layout is
#: questioned, and what counts: the backward 1X circle at least BACKWARD_1X_RATIO times
#: the forward one and at least BACKWARD_1X_MIN of the clearance.  Unbalance whirls
#: forward at 1X on this model's isotropic machine, so a backward 1X that lasts means
#: the probe pair is mirrored (or the shaft turns from the Y probe to the X probe).
LAYOUT_WINDOWS = 5
BACKWARD_1X_RATIO = 2.0
BACKWARD_1X_MIN = 0.01

#: Message of the status while the detector compiles its analysis code (or loads it
#: from numba's cache) before it subscribes to the probe stream.
STARTING_TEXT = 'starting: compiling analysis code'
#: Level of each regime before the dry-whip persistence rule.
REGIME_LEVELS: Dict[Regime, int] = {
    Regime.NO_CONTACT: OK,
    Regime.INTERMITTENT_RUB: WARN,
    Regime.FORWARD_RUB: WARN,
    Regime.BACKWARD_SLIP: WARN,
    Regime.CONTINUOUS_CROSSING: WARN,
    Regime.STICK_SLIP: WARN,
    Regime.PURE_ROLLING: WARN,
    Regime.UNDETERMINED: WARN,
}

_REGIME_TEXT = {
    Regime.NO_CONTACT: 'no contact',
    Regime.INTERMITTENT_RUB: 'intermittent rub',
    Regime.FORWARD_RUB: 'full-contact forward rub',
    Regime.BACKWARD_SLIP: 'full-contact backward slip',
    Regime.CONTINUOUS_CROSSING: 'rub with continuous slip crossing',
    Regime.STICK_SLIP: 'stick-slip rub',
    Regime.PURE_ROLLING: 'pure rolling (dry whip, backward whirl)',
    Regime.UNDETERMINED: 'regime undetermined',
}


class StatusBuilder:
    """
    Turn window reports, input faults and the stream's age into the machine's status.

    Parameters
    ----------
    machine : str
        Machine name (hardware_id).
    name : str
        Status name, e.g. ``'detector: rotor_sim'``.
    dry_whip_windows : int
        Consecutive pure-rolling windows after which the level is ERROR.
    stale_timeout_s : float
        Time without probe blocks after which the status is STALE [s].
    orbit_setpoints : (float, float) or None
        Alert and Danger setpoints of the orbit size over the clearance (None: none).

    """

    def __init__(self, machine: str, name: str, dry_whip_windows: int = 3,
                 stale_timeout_s: float = 2.0,
                 orbit_setpoints: Optional[Tuple[float, float]] = None) -> None:
        """Start before the first window."""
        if int(dry_whip_windows) != dry_whip_windows or dry_whip_windows < 1:
            raise ValueError(f'dry_whip_windows must be an integer >= 1, got '
                             f'{dry_whip_windows!r}')
        if not (math.isfinite(stale_timeout_s) and stale_timeout_s > 0):
            raise ValueError(f'stale_timeout_s must be finite and > 0, got '
                             f'{stale_timeout_s!r}')
        self.machine = machine
        self.name = name
        self.dry_whip_windows = int(dry_whip_windows)
        self.stale_timeout_s = float(stale_timeout_s)
        self.orbit_setpoints = orbit_setpoints
        self.last: Optional[WindowReport] = None
        #: Whether ``last`` is the verdict from before a window restart (:meth:`hold`).
        self.held = False
        self._held_why = ''
        self.rolling_run = 0  #: consecutive pure-rolling windows
        self.backward_1x_run = 0  #: consecutive windows with a backward 1X (see LAYOUT_*)
        self.windows = 0  #: windows analysed since the start
        self.regime_counts: Dict[str, int] = {}

    def update(self, report: WindowReport) -> None:
        """Take the report of a new window."""
        self.last = report
        self.held = False
        self.windows += 1
        key = report.regime.value
        self.regime_counts[key] = self.regime_counts.get(key, 0) + 1
        if report.regime == Regime.PURE_ROLLING:
            self.rolling_run += 1
        else:
            self.rolling_run = 0
        fwd, bwd = report.forward_1x_m, report.backward_1x_m
        backward = (math.isfinite(fwd) and math.isfinite(bwd)
                    and bwd >= BACKWARD_1X_RATIO * fwd
                    and bwd >= BACKWARD_1X_MIN * report.clearance_m)
        self.backward_1x_run = self.backward_1x_run + 1 if backward else 0

    @property
    def layout_warning(self) -> Optional[str]:
        """Return the WARN clause of a 1X precessing backward for LAYOUT_WINDOWS windows."""
        if self.backward_1x_run < LAYOUT_WINDOWS:
            return None
        return (f'the 1X orbit precesses backward in {self.backward_1x_run} consecutive '
                'windows: probe pair mirrored, or the shaft turns from the Y probe to the X '
                'probe? (probe_x_angle_deg, probe_y_angle_deg; the whirl directions are '
                'reversed until fixed)')

    @property
    def dry_whip(self) -> bool:
        """Whether pure rolling has lasted ``dry_whip_windows`` windows (the ERROR rule)."""
        return (self.last is not None and self.last.regime == Regime.PURE_ROLLING
                and self.rolling_run >= self.dry_whip_windows)

    def reset(self) -> None:
        """Forget the current regime (after a gap or a stale stream: no stale verdict)."""
        self.last = None
        self.held = False
        self.rolling_run = 0
        self.backward_1x_run = 0

    def hold(self, why: str = 'the window restart') -> None:
        """
        Keep the last verdict through a window restart (an input fault, new parameters).

        The level and the consecutive pure-rolling count stay until the next window
        replaces them; the message says that the verdict is the one from before ``why``.
        """
        self.held = self.last is not None
        self._held_why = why

    def regime_level(self) -> Tuple[int, str]:
        """Level and text of the current regime alone (STALE before the first window)."""
        s = self.last
        if s is None:
            # No verdict yet: OK would claim "no contact" for a machine nobody has seen.
            return STALE, 'waiting for the first complete window'
        level = REGIME_LEVELS[s.regime]
        text = _REGIME_TEXT[s.regime]
        if s.regime == Regime.PURE_ROLLING:
            whirl = f'{s.whirl_hz:+.1f} Hz' if math.isfinite(s.whirl_hz) else 'n/a'
            if self.dry_whip:
                level = ERROR
                text = (f'sustained dry whip: pure rolling backward whirl at {whirl} for '
                        f'{self.rolling_run} windows')
            else:
                text = f'{text} at {whirl} ({self.rolling_run}/{self.dry_whip_windows} ' \
                       f'windows)'
        elif s.regime == Regime.STICK_SLIP:
            text = f'{text}, tau_rel {s.tau_rel:.2f}'
        elif s.regime == Regime.UNDETERMINED:
            text = f'{text}: {s.reason}'
        # Never claim more certainty than the window holds: name the slips its noise
        # cannot tell from sticking (the statement's clause after the regime name).
        _, sep, limit = s.statement.partition('; ')
        if sep:
            text = f'{text}; {limit}'
        if self.held:
            text += f' (last window, before {self._held_why})'
        return self._orbit_level(s, level, text)

    def _orbit_level(self, s: WindowReport, level: int, text: str) -> Tuple[int, str]:
        """Raise the level by the orbit-size setpoints: Alert → WARN, Danger → ERROR."""
        state = self.orbit_state(s.max_over_clearance)
        if state in ('alert', 'danger'):
            name, setpoint = (('Danger', self.orbit_setpoints[1]) if state == 'danger' else
                              ('Alert', self.orbit_setpoints[0]))
            level = ERROR if state == 'danger' else max(level, WARN)
            text = (f'{text}; orbit {s.max_over_clearance:.2f} of the clearance, at or above '
                    f'{name} {setpoint:g}')
        return level, text

    def level(self, now: float, last_block: Optional[float],
              faults: Sequence[FaultRecord] = (), warnings: Sequence[str] = ()) -> int:
        """Return the level :meth:`status` would report (without building it)."""
        if last_block is None or now - last_block > self.stale_timeout_s:
            return STALE
        others = [f.level for f in faults] + [WARN for _ in warnings]
        if self.last is None:
            # Without a verdict an input fault or a warning is what is known; STALE else.
            return max(others) if others else STALE
        return max([self.regime_level()[0]] + others)

    def status(self, now: float, last_block: Optional[float],
               faults: Sequence[FaultRecord] = (), extra: Sequence[Tuple[str, str]] = (),
               warnings: Sequence[str] = ()) -> Status:
        """
        Build the status at time ``now``.

        Parameters
        ----------
        now : float
            Current monotonic time [s].
        last_block : float or None
            Monotonic time the last good probe block arrived (None: none yet).
        faults : sequence of FaultRecord
            Active input faults (:meth:`FaultTracker.active`).
        extra : sequence of (str, str)
            More key/values to append (counters of the node).
        warnings : sequence of str
            Clauses that raise the level to at least WARN and are appended to the
            message (e.g. a typed μ far outside the friction estimate).

        Returns
        -------
        Status

        """
        _, text = self.regime_level()
        age = math.inf if last_block is None else now - last_block
        stale = age > self.stale_timeout_s
        if stale:
            text = ('no probe data received yet' if last_block is None else
                    f'probe stream stale: no block for {age:.1f} s')
        level = self.level(now, last_block, faults, warnings)
        for w in warnings:
            text += f'; {w}'
        if faults:
            f = faults[0]
            text += f'; input fault {f.kind}: {f.detail}'
            if len(faults) > 1:
                text += f' (+{len(faults) - 1} more kind(s))'
        values = self.key_values(stale, age)
        for f in faults:
            values.append((f'fault_{f.kind}', f'{f.episode_count}x: {f.detail}'))
        values.extend(extra)
        return Status(level, self.name, text, self.machine, values)

    def starting(self, seconds: float, extra: Sequence[Tuple[str, str]] = ()) -> Status:
        """
        Build the status of a detector that compiles its analysis code (not listening yet).

        STALE: nothing is known about the machine yet; the message says why.

        Parameters
        ----------
        seconds : float
            Time since the compilation started [s].
        extra : sequence of (str, str)
            More key/values to append (counters of the node).

        """
        values = [('regime', ''), ('stream', 'starting'), ('starting_s', fmt(seconds))]
        return Status(STALE, self.name, f'{STARTING_TEXT} ({seconds:.0f} s)', self.machine,
                      values + list(extra))

    def orbit_state(self, ratio: float) -> str:
        """Return 'danger', 'alert', 'ok' for an orbit size over the clearance ('' unknown)."""
        if self.orbit_setpoints is None or not math.isfinite(ratio):
            return ''
        alert, danger = self.orbit_setpoints
        return 'danger' if ratio >= danger else 'alert' if ratio >= alert else 'ok'

    def key_values(self, stale: bool, age: float) -> List[Tuple[str, str]]:
        """Key/values of the current window (empty strings before the first one)."""
        s = self.last
        kv: List[Tuple[str, str]] = [
            ('stream', 'stale' if stale else 'ok'),
            ('last_block_age_s', fmt(float(age))),
            ('windows', str(self.windows)),
            ('dry_whip_windows', str(self.rolling_run)),
            ('backward_1x_windows', str(self.backward_1x_run)),
        ]
        if s is None:
            return [('regime', '')] + kv
        kv = [
            ('regime', s.regime.value),
            ('confidence', fmt(s.confidence)),
            ('regime_reason', s.reason),
            ('tau_rel', fmt(s.tau_rel)),
            ('regime_statement', s.statement),
            ('detection_limit_m_s', fmt(s.detection_limit_m_s)),
            ('detection_limit_rel', fmt(s.detection_limit_rel)),
            ('probe_scale_error', fmt(s.scale_error)),
            ('runout_compensation', s.runout_source if s.runout_active else 'off'),
            ('contact_fraction', fmt(s.contact_fraction)),
            ('crossings', str(s.crossings)),
            ('whirl_frequency_hz', fmt(s.whirl_hz)),
            ('whirl_direction', s.whirl_direction),
            ('backward_forward_ratio', fmt(s.backward_forward_ratio)),
            ('backward_line_hz', fmt(s.backward_hz)),
            ('backward_line_m', fmt(s.backward_amp_m)),
            ('forward_1x_m', fmt(s.forward_1x_m)),
            ('backward_1x_m', fmt(s.backward_1x_m)),
            ('precession_1x', s.precession),
            ('speed_rpm', fmt(s.speed_rpm)),
            ('omega', fmt(s.omega)),
            ('omega_c', fmt(s.omega_c)),
            ('omega_over_omega_c', fmt(s.omega_ratio)),
            ('critical_speed_rpm', fmt(s.critical_rpm)),
            ('mu_lim', fmt(s.mu_lim)),
            ('rolling_possible', fmt(s.rolling_possible)),
            ('rolling_observed', fmt(s.rolling_observed)),
            ('disagreement', fmt(s.disagreement)),
            ('analytic', s.analytic_note),
            ('mu_source', s.mu_source),
            ('mu_used', fmt(s.mu_used)),
            ('orbit_radius_max_m', fmt(s.radius_max_m)),
            ('orbit_max_over_clearance', fmt(s.max_over_clearance)),
            ('orbit_setpoint', self.orbit_state(s.max_over_clearance)),
            ('orbit_alert_ratio', fmt(self.orbit_setpoints[0]) if self.orbit_setpoints
             else 'nan'),
            ('orbit_danger_ratio', fmt(self.orbit_setpoints[1]) if self.orbit_setpoints
             else 'nan'),
            ('window_stamp_s', fmt(s.stamp_s)),
        ] + kv
        return kv
