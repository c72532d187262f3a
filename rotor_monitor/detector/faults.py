"""
Input faults of the detector: their kinds and levels, counted, throttled and held.

A fault kind is *active* from an occurrence until ``hold_s`` passes without another and
raises the status to its level meanwhile (WARN for stream timing, ERROR for unusable
data); :class:`FaultTracker` decides when to log (once per episode, then throttled).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Dict, List, Optional

from rotor_monitor.interface.diagnostics import ERROR, WARN

#: Input fault kinds of the detector and their levels.  The decoder's StreamError kinds
#: (rotor_monitor.interface.probe_stream.ERROR_KINDS) are reported as
#: ``malformed_<kind>`` at ERROR, except those named here.
FAULT_LEVELS: Dict[str, int] = {
    'stamp_backwards': WARN,     # a block older than the previous one (restart, replay)
    'stamp_repeated': WARN,      # the same block stamp again (duplicate, dropped)
    'stamp_gap': WARN,           # blocks missing: the window restarts after the gap
    'sample_rate_change': WARN,  # spacing differs from the expected rate: re-configured
    'rotor_state': WARN,         # a rotor_state message that cannot be used
    'multiple_publishers': ERROR,  # two or more drivers on probes: whose data is it?
    'malformed_non_finite': ERROR,  # NaN or inf samples
    'malformed_empty': ERROR,
    'malformed_too_large': ERROR,
    'analysis_error': ERROR,     # the DSP refused a window (message names why)
    'probe_clipped': ERROR,      # readings beyond a probe's linear range (NOT OK)
}


def fault_level(kind: str) -> int:
    """Return the level of an input fault kind (ERROR for any malformed message)."""
    if kind in FAULT_LEVELS:
        return FAULT_LEVELS[kind]
    return ERROR if kind.startswith('malformed_') else WARN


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
