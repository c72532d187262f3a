"""
The detector's input stream: decoding, time base, loss, publishers, faults, staleness.

:class:`StreamIntake` takes each probe message or decoded block and says whether the
analysis may use it (:class:`Admission`): it decodes the message
(:mod:`rotor_monitor.interface.probe_stream`), checks the time base
(:mod:`rotor_monitor.detector.stream_checks`), counts the blocks taken, dropped and lost
(from the publisher's sequence numbers, or else from stamp gaps), follows one stream when
several drivers publish, reports each input fault once per episode
(:mod:`rotor_monitor.detector.faults`: a log line and a Rerun event) and notices a stale
stream.  What the analysis does with an admitted block is
:class:`~rotor_monitor.detector.core.DetectorCore`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, List, Mapping, Optional, Tuple

from rotor_monitor.detector.faults import FaultTracker
from rotor_monitor.detector.stream_checks import StreamChecker
from rotor_monitor.interface.diagnostics import fmt, level_name, OK, WARN
from rotor_monitor.interface.probe_stream import (decode_block, decode_rotor_state, FRAME_ID,
                                                  ProbeBlock, StreamError)


@dataclass(frozen=True)
class Admission:
    """
    What the analysis does with a block: use it (after a restart?) or drop it.

    A block dropped after a stale stream still restarts the windows (the resynchronisation
    came before the check that dropped it).
    """

    accept: bool                         #: whether the block is analysed
    restarts: int = 0                    #: window restarts it causes (counted), 0 to 2
    new_rate_hz: Optional[float] = None  #: the stream's new sample rate, if it changed


DROP = Admission(False)


class StreamIntake:
    """
    The input stream's bookkeeping.

    Parameters
    ----------
    faults : FaultTracker
        Where input faults are counted and held.
    log : callable
        ``log(level, text)`` with a diagnostics level int.
    rerun : RerunLogger
        Where fault and stream events are recorded.
    rate_hz : float
        Expected sample rate [Hz].
    max_gap_samples : float
        Largest gap between blocks that is still one stream [samples].

    """

    def __init__(self, faults: FaultTracker, log: Callable[[int, str], None], rerun: Any,
                 rate_hz: float, max_gap_samples: float) -> None:
        """Start stale (the first block resynchronises) with zero counts."""
        self.faults = faults
        self.log = log
        self.rerun = rerun
        self.blocks = 0            #: good blocks accepted
        self.dropped = 0           #: blocks refused or dropped
        self.lost = 0              #: blocks sent but never received (sequence or stamp gap)
        self.resets = 0            #: window restarts after a fault
        self.probe_publishers: Tuple[str, ...] = ()   # from the graph, at each tick
        self.last_block: Optional[float] = None   # monotonic time of the last good block
        #: Stamp of the last sample received [s]; 0 before the first good block, when
        #: nothing is written on the recording's stamp timeline (a status or fault logged at
        #: stamp 0 would stretch the recording's time range back to 1970).
        self.last_stamp_s: float = 0.0
        self.rotor_state_rpm = math.nan
        self.stale = True
        self._last_sequence: Optional[int] = None
        self.rebuild(rate_hz, max_gap_samples)

    def rebuild(self, rate_hz: float, max_gap_samples: float) -> None:
        """Expect a new sample rate (or gap tolerance) from the next block on."""
        self.rate_hz = float(rate_hz)
        self.checker = StreamChecker(rate_hz, max_gap_samples)

    def fault(self, kind: str, detail: str, now: float) -> None:
        """Report an input fault: counted; logged and recorded once per episode."""
        line = self.faults.report(kind, detail, now)
        if line is not None:
            level = self.faults.records[kind].level
            self.log(level, line)
            if self.last_block is not None:  # else no stamp yet (see last_stamp_s)
                self.rerun.log_event(self.last_stamp_s, line, level_name(level))

    def decode(self, msg: Any, info: Optional[Mapping[str, Any]], max_block_size: int,
               now: float) -> Tuple[Optional[ProbeBlock], bool]:
        """
        Decode a probe message; count the blocks lost before it.

        Returns
        -------
        block : ProbeBlock or None
            The block, or None if the message was malformed (reported, dropped).
        exact_loss : bool
            Whether losses are counted from sequence numbers (else from stamp gaps).

        """
        sequence = None if info is None else info.get('publication_sequence_number')
        if sequence is not None:
            self._count_lost(int(sequence))
        try:
            blk = decode_block(msg, max_block_size=max_block_size, expected_frame_id=FRAME_ID)
        except StreamError as exc:
            self.dropped += 1
            self.fault(f'malformed_{exc.kind}', exc.message, now)
            return None, False
        except Exception as exc:  # noqa: B902 - a broken message must never stop the node
            self.dropped += 1
            self.fault('malformed_type', f'undecodable message: {exc!r}', now)
            return None, False
        return blk, sequence is not None

    def _count_lost(self, sequence: int) -> None:
        # A publisher numbers its messages 1, 2, ...: a jump forward is messages lost on
        # the way (in DDS or in the full subscription queue), whatever the stamps say; a
        # step back is a restarted publisher. Two publishers interleave their numbers, so
        # nothing is counted then, and the count starts afresh after them.
        if len(self.probe_publishers) > 1:
            self._last_sequence = None
            return
        last, self._last_sequence = self._last_sequence, sequence
        if last is not None and sequence > last + 1:
            self.lost += sequence - last - 1

    def admit(self, blk: ProbeBlock, now: float, exact_loss: bool) -> Admission:
        """Check a block's time base against the stream (then :meth:`take` it if used)."""
        restarts = 0
        if self.stale:
            # First block after start-up or a stale stream: resynchronise, no gap fault.
            if self.last_block is not None:
                self.log(OK, 'probe stream resumed; resynchronised')
                self.rerun.log_event(blk.stamp_ns * 1e-9, 'probe stream resumed', 'OK')
            self.checker.reset()
            restarts += 1
            self.stale = False
        elif len(self.probe_publishers) > 1 and not self.checker.continues(blk):
            # Two drivers interleave two streams: analyse the one already followed.
            self.dropped += 1
            self.fault('multiple_publishers', f'{self.publishers_text()}; a block that '
                       'does not continue the analysed stream was dropped', now)
            return DROP
        new_rate_hz = None
        fault = self.checker.check(blk)
        if fault is not None:
            self.fault(fault.kind, fault.detail, now)
            if fault.drop:
                # Dropped, but a resynchronisation before the check still restarts.
                self.dropped += 1
                self.resets += restarts
                return Admission(False, restarts)
            new_rate_hz = fault.new_rate_hz
            if not exact_loss:
                self.lost += int(round(fault.missing_blocks))
            restarts += 1
        self.resets += restarts
        return Admission(True, restarts, new_rate_hz)

    def take(self, blk: ProbeBlock) -> None:
        """Count an admitted block as taken."""
        self.blocks += 1
        self.last_stamp_s = float(blk.t[-1])

    def publishers_text(self) -> str:
        """Return the fault text naming the publishers of the probe stream."""
        names = ', '.join(self.probe_publishers)
        return f'{len(self.probe_publishers)} publishers on probes ({names})'

    def watch_publishers(self, names: Tuple[str, ...], now: float) -> None:
        """Take the graph's publishers of ``probes``; more than one is a fault."""
        self.probe_publishers = names
        if len(names) > 1 and not any(f.kind == 'multiple_publishers'
                                      for f in self.faults.active(now)):
            # The graph alone (no block needed): once per hold time while it lasts.
            self.fault('multiple_publishers', self.publishers_text(), now)

    def check_stale(self, now: float, timeout_s: float) -> bool:
        """Whether the stream went stale just now (logged and recorded once)."""
        age = math.inf if self.last_block is None else now - self.last_block
        if age <= timeout_s or self.stale:
            return False
        self.stale = True
        msg = f'probe stream stale: no block for {age:.1f} s'
        self.log(WARN, msg)
        self.rerun.log_event(self.last_stamp_s, msg, 'STALE')
        return True

    def on_rotor_state(self, msg: Any, now: float) -> None:
        """Take one ``rotor_state`` message (speed for the status; faults reported)."""
        try:
            _, _, speed = decode_rotor_state(msg)
        except StreamError as exc:
            self.fault('rotor_state', f'{exc.kind}: {exc.message}', now)
            return
        except Exception as exc:  # noqa: B902 - never let a message stop the node
            self.fault('rotor_state', f'undecodable message: {exc!r}', now)
            return
        self.rotor_state_rpm = speed * 60.0 / (2.0 * math.pi)

    def values(self) -> List[Tuple[str, str]]:
        """Return the stream's key/values for the status, in order."""
        return [
            ('blocks', str(self.blocks)),
            ('blocks_dropped', str(self.dropped)),
            ('blocks_lost', str(self.lost)),
            ('probe_publishers', str(len(self.probe_publishers))),
            ('window_restarts', str(self.resets)),
            ('input_faults', str(self.faults.total())),
            ('sample_rate_hz', fmt(self.rate_hz)),
            ('rotor_state_speed_rpm', fmt(self.rotor_state_rpm)),
        ]
