"""
The detector's status: level, message and key/values per machine, and input faults.

Everything here is ROS-free except :func:`make_diagnostic_array`, which imports
diagnostic_msgs when called.  Levels are plain ints with the values of
diagnostic_msgs/DiagnosticStatus (OK 0, WARN 1, ERROR 2, STALE 3); :func:`level_byte`
turns them into the ``bytes`` that rclpy's message fields hold.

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

Input faults (:class:`FaultTracker`) raise the level to their own (WARN for stream timing,
ERROR for unusable data) for ``hold_s`` after their last occurrence; a stream without
blocks for ``stale_timeout_s`` is STALE.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

from rotor_monitor.core.regimes import Regime

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}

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

#: Input fault kinds of the detector and their levels.  The decoder's StreamError kinds
#: (rotor_monitor.stream.ERROR_KINDS) are reported as ``malformed_<kind>`` at ERROR,
#: except those named here.
FAULT_LEVELS: Dict[str, int] = {
    'stamp_backwards': WARN,     # a block older than the previous one (restart, replay)
    'stamp_repeated': WARN,      # the same block stamp again (duplicate, dropped)
    'stamp_gap': WARN,           # blocks missing: the window restarts after the gap
    'sample_rate_change': WARN,  # spacing differs from the expected rate: re-configured
    'rotor_state': WARN,         # a rotor_state message that cannot be used
    'malformed_non_finite': ERROR,  # NaN or inf samples
    'malformed_empty': ERROR,
    'malformed_too_large': ERROR,
    'analysis_error': ERROR,     # the DSP refused a window (message names why)
}


def level_name(level: int) -> str:
    """Return 'OK', 'WARN', 'ERROR' or 'STALE' for a level int."""
    return LEVEL_NAMES.get(int(level), str(level))


def fault_level(kind: str) -> int:
    """Return the level of an input fault kind (ERROR for any malformed message)."""
    if kind in FAULT_LEVELS:
        return FAULT_LEVELS[kind]
    return ERROR if kind.startswith('malformed_') else WARN


def fmt(value: Any) -> str:
    """Format a value for a KeyValue: repr for floats ('nan', 'inf' kept), lower-case bools."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, Regime):
        return value.value
    return str(value)


@dataclass
class FaultRecord:
    """
    Occurrences of one input fault kind.

    Attributes
    ----------
    kind : str
        Fault kind (e.g. 'stamp_gap', 'malformed_fields').
    level : int
        Level it raises the status to while active.
    count : int
        Occurrences since the node started.
    episode_count : int
        Occurrences in the current episode (since it became active).
    detail : str
        Text of the last occurrence.
    first, last : float
        Time of the first occurrence of the episode and of the last one [s, monotonic].
    logged : float
        When a log line was last emitted for it [s, monotonic].
    suppressed : int
        Occurrences since that log line that were not logged.

    """

    kind: str
    level: int
    count: int = 0
    episode_count: int = 0
    detail: str = ''
    first: float = -math.inf
    last: float = -math.inf
    logged: float = -math.inf
    suppressed: int = 0


class FaultTracker:
    """
    Count input faults by kind, decide when to log them, and which are active.

    A kind is *active* from an occurrence until ``hold_s`` passes without another; an
    episode is one such active stretch.  :meth:`report` asks for a log line at the first
    occurrence of an episode and then at most once per ``log_throttle_s`` (with the
    number of occurrences in between), so that a fault repeating at the block rate gives
    one line, not thousands.

    Parameters
    ----------
    hold_s : float
        How long a fault keeps the status raised after its last occurrence [s].
    log_throttle_s : float
        Shortest interval between two log lines of one kind [s].

    """

    def __init__(self, hold_s: float = 5.0, log_throttle_s: float = 10.0) -> None:
        """Start with no faults."""
        if not (math.isfinite(hold_s) and hold_s >= 0):
            raise ValueError(f'hold_s must be finite and >= 0, got {hold_s!r}')
        if not (math.isfinite(log_throttle_s) and log_throttle_s >= 0):
            raise ValueError(f'log_throttle_s must be finite and >= 0, got {log_throttle_s!r}')
        self.hold_s = float(hold_s)
        self.log_throttle_s = float(log_throttle_s)
        self.records: Dict[str, FaultRecord] = {}

    def report(self, kind: str, detail: str, now: float) -> Optional[str]:
        """
        Record one occurrence of a fault.

        Parameters
        ----------
        kind : str
            Fault kind.
        detail : str
            What exactly went wrong (names the field, value or stamp).
        now : float
            Current monotonic time [s].

        Returns
        -------
        str or None
            The log line to emit now, or None if throttled.

        """
        rec = self.records.get(kind)
        if rec is None:
            rec = self.records[kind] = FaultRecord(kind, fault_level(kind))
        new_episode = now - rec.last > self.hold_s
        if new_episode:
            rec.first, rec.episode_count = now, 0
        rec.count += 1
        rec.episode_count += 1
        rec.detail = detail
        rec.last = now
        if new_episode or now - rec.logged >= self.log_throttle_s:
            extra = f' ({rec.suppressed} more since the last report)' if rec.suppressed \
                else ''
            rec.logged, rec.suppressed = now, 0
            return f'input fault {kind}: {detail}{extra}'
        rec.suppressed += 1
        return None

    def active(self, now: float) -> List[FaultRecord]:
        """Return the faults active at ``now``, highest level first, then most recent."""
        act = [r for r in self.records.values() if now - r.last <= self.hold_s]
        return sorted(act, key=lambda r: (-r.level, -r.last))

    def total(self) -> int:
        """Return the number of faults of all kinds since the start."""
        return sum(r.count for r in self.records.values())


@dataclass
class WindowSummary:
    """
    The numbers the status reports about one analysis window (SI units unless noted).

    Attributes
    ----------
    stamp_s : float
        Time of the window's last sample [s].
    regime : Regime
        Estimated regime.
    confidence : float
        Regime confidence in [0, 1].
    reason : str
        Why the regime was chosen.
    tau_rel : float
        Sticking fraction of the window (the τ_rel estimate).
    contact_fraction : float
        Fraction of the samples in contact (R ≥ R0).
    crossings : int
        Zero crossings of V_rel without sticking.
    whirl_hz : float
        Mean whirl frequency φ'·f_n (negative: backward) [Hz].
    whirl_direction : str
        'forward', 'backward' or 'none'.
    speed_rpm : float
        Rotor speed from the keyphasor [rpm].
    omega : float
        Nondimensional speed Ω.
    omega_c : float
        Critical speed Ω_c of Eq. (19) (NaN: μ ≤ μ_lim).
    omega_ratio : float
        Ω / Ω_c (0 when Ω_c is NaN).
    critical_rpm : float
        Ω_c in rpm (NaN when none).
    mu_lim : float
        μ_lim of the configured machine.
    rolling_possible, rolling_observed, disagreement : bool
        The analytic check.
    analytic_note : str
        Its summary text.
    forward_1x_m, backward_1x_m : float
        1X forward and backward circle radii (0-pk) [m].
    backward_hz, backward_amp_m : float
        Dominant backward line of the full spectrum [Hz] (negative) and 0-pk amplitude.
    backward_forward_ratio : float
        Dominant backward line / forward 1X.
    precession : str
        Precession of the 1X ellipse: 'forward', 'backward' or 'line'.
    radius_max_m : float
        Largest orbit radius of the window [m].
    max_over_clearance : float
        radius_max / clearance.

    """

    stamp_s: float
    regime: Regime
    confidence: float = math.nan
    reason: str = ''
    tau_rel: float = math.nan
    contact_fraction: float = math.nan
    crossings: int = 0
    whirl_hz: float = math.nan
    whirl_direction: str = 'none'
    speed_rpm: float = math.nan
    omega: float = math.nan
    omega_c: float = math.nan
    omega_ratio: float = math.nan
    critical_rpm: float = math.nan
    mu_lim: float = math.nan
    rolling_possible: bool = False
    rolling_observed: bool = False
    disagreement: bool = False
    analytic_note: str = ''
    forward_1x_m: float = math.nan
    backward_1x_m: float = math.nan
    backward_hz: float = math.nan
    backward_amp_m: float = math.nan
    backward_forward_ratio: float = math.nan
    precession: str = 'line'
    radius_max_m: float = math.nan
    max_over_clearance: float = math.nan


def summarize(result: Any, natural_frequency_hz: float, stamp_s: float) -> WindowSummary:
    """
    Extract the reported numbers from a :class:`rotor_monitor.dsp.WindowResult`.

    Parameters
    ----------
    result : rotor_monitor.dsp.WindowResult
        One analysed window.
    natural_frequency_hz : float
        f_n, to convert Ω and Ω_c to rpm (rpm = 60 f_n Ω).
    stamp_s : float
        Time of the window's last sample [s].

    Returns
    -------
    WindowSummary

    """
    kin, reg, chk, lines, ell = (result.kinematics, result.regime, result.analytic,
                                 result.lines, result.ellipse)
    rpm_per_omega = 60.0 * natural_frequency_hz
    return WindowSummary(
        stamp_s=float(stamp_s), regime=reg.regime, confidence=float(reg.confidence),
        reason=reg.reason, tau_rel=float(kin.stick_fraction),
        contact_fraction=float(kin.contact_fraction), crossings=int(kin.crossings),
        whirl_hz=float(kin.whirl_hz), whirl_direction=kin.whirl_direction,
        speed_rpm=float(kin.omega_mean * rpm_per_omega), omega=float(kin.omega_mean),
        omega_c=float(chk.omega_c), omega_ratio=float(chk.omega_ratio),
        critical_rpm=float(chk.omega_c * rpm_per_omega), mu_lim=float(chk.mu_lim),
        rolling_possible=bool(chk.rolling_possible),
        rolling_observed=bool(chk.rolling_observed), disagreement=bool(chk.disagreement),
        analytic_note=chk.note, forward_1x_m=float(lines.forward_1x),
        backward_1x_m=float(lines.backward_1x), backward_hz=float(lines.backward_hz),
        backward_amp_m=float(lines.backward_amp),
        backward_forward_ratio=float(lines.backward_to_1x), precession=ell.precession,
        radius_max_m=float(result.orbit.radius_max),
        max_over_clearance=float(result.orbit.max_over_clearance))


@dataclass
class Status:
    """
    One machine's status, ready to become a diagnostic_msgs/DiagnosticStatus.

    Attributes
    ----------
    level : int
        OK, WARN, ERROR or STALE.
    name : str
        Status name.
    message : str
        One-line summary naming the regime and any input fault.
    hardware_id : str
        Machine name.
    values : list of (str, str)
        Key/values.

    """

    level: int
    name: str
    message: str
    hardware_id: str
    values: List[Tuple[str, str]] = field(default_factory=list)

    def value(self, key: str) -> Optional[str]:
        """Return the value of a key, or None."""
        for k, v in self.values:
            if k == key:
                return v
        return None


class StatusBuilder:
    """
    Turn window summaries, input faults and the stream's age into the machine's status.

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

    """

    def __init__(self, machine: str, name: str, dry_whip_windows: int = 3,
                 stale_timeout_s: float = 2.0) -> None:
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
        self.last: Optional[WindowSummary] = None
        self.rolling_run = 0  #: consecutive pure-rolling windows
        self.windows = 0  #: windows analysed since the start
        self.regime_counts: Dict[str, int] = {}

    def update(self, summary: WindowSummary) -> None:
        """Take the summary of a new window."""
        self.last = summary
        self.windows += 1
        key = summary.regime.value
        self.regime_counts[key] = self.regime_counts.get(key, 0) + 1
        if summary.regime == Regime.PURE_ROLLING:
            self.rolling_run += 1
        else:
            self.rolling_run = 0

    def reset(self) -> None:
        """Forget the current regime (after a gap or a stale stream: no stale verdict)."""
        self.last = None
        self.rolling_run = 0

    def regime_level(self) -> Tuple[int, str]:
        """Level and text of the current regime alone (OK before the first window)."""
        s = self.last
        if s is None:
            return OK, 'waiting for the first complete window'
        level = REGIME_LEVELS[s.regime]
        text = _REGIME_TEXT[s.regime]
        if s.regime == Regime.PURE_ROLLING:
            whirl = f'{s.whirl_hz:+.1f} Hz' if math.isfinite(s.whirl_hz) else 'n/a'
            if self.rolling_run >= self.dry_whip_windows:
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
        return level, text

    def status(self, now: float, last_block: Optional[float],
               faults: Sequence[FaultRecord] = (), extra: Sequence[Tuple[str, str]] = ()
               ) -> Status:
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

        Returns
        -------
        Status

        """
        level, text = self.regime_level()
        age = math.inf if last_block is None else now - last_block
        stale = age > self.stale_timeout_s
        if stale:
            level = STALE
            text = ('no probe data received yet' if last_block is None else
                    f'probe stream stale: no block for {age:.1f} s')
        for f in faults:
            level = max(level, f.level) if level != STALE else level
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

    def key_values(self, stale: bool, age: float) -> List[Tuple[str, str]]:
        """Key/values of the current window (empty strings before the first one)."""
        s = self.last
        kv: List[Tuple[str, str]] = [
            ('stream', 'stale' if stale else 'ok'),
            ('last_block_age_s', fmt(float(age))),
            ('windows', str(self.windows)),
            ('dry_whip_windows', str(self.rolling_run)),
        ]
        if s is None:
            return [('regime', '')] + kv
        kv = [
            ('regime', s.regime.value),
            ('confidence', fmt(s.confidence)),
            ('regime_reason', s.reason),
            ('tau_rel', fmt(s.tau_rel)),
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
            ('orbit_radius_max_m', fmt(s.radius_max_m)),
            ('orbit_max_over_clearance', fmt(s.max_over_clearance)),
            ('window_stamp_s', fmt(s.stamp_s)),
        ] + kv
        return kv


def level_byte(level: int) -> bytes:
    """Return a level int as the ``bytes`` value of DiagnosticStatus.level in rclpy."""
    return bytes([int(level)])


def make_diagnostic_array(stamp_ns: int, statuses: Sequence[Status]) -> Any:
    """
    Assemble a diagnostic_msgs/DiagnosticArray from statuses (imports diagnostic_msgs).

    Parameters
    ----------
    stamp_ns : int
        Header stamp [ns].
    statuses : sequence of Status
        One per machine.

    Returns
    -------
    diagnostic_msgs.msg.DiagnosticArray

    """
    from diagnostic_msgs.msg import DiagnosticArray

    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    arr.status = [to_message(s) for s in statuses]
    return arr


def to_message(status: Status) -> Any:
    """Convert a :class:`Status` to diagnostic_msgs/DiagnosticStatus."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    levels = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN,
              ERROR: DiagnosticStatus.ERROR, STALE: DiagnosticStatus.STALE}
    return DiagnosticStatus(level=levels[status.level], name=status.name,
                            message=status.message, hardware_id=status.hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in status.values])
