"""
Checks of the probe stream, block after block: its time base and its readings' range.

The time base: rate, repeats, steps back, gaps; the range: readings clipped at the end
of the probes' linear range.

:class:`StreamChecker` compares each decoded block with the expected sample rate and
with the previous block, :class:`RangeCheck` looks for readings at the probes' limit;
both name what is wrong as a :class:`StreamFault` (its kind is one of
:data:`rotor_monitor.detector.faults.FAULT_LEVELS` or ``nonuniform_sampling``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from rotor_monitor.interface.probe_stream import ProbeBlock

#: Relative deviation of a block's sample spacing from the expected period that counts as
#: a sample-rate change (or, inside one block, as non-uniform sampling).
RATE_TOLERANCE = 0.01


@dataclass(frozen=True)
class StreamFault:
    """
    A problem with one probe block found by :class:`StreamChecker`.

    Attributes
    ----------
    kind : str
        Fault kind (see :data:`rotor_monitor.detector.faults.FAULT_LEVELS`).
    detail : str
        What exactly was wrong.
    drop : bool
        Whether the block must be dropped (True) or starts a fresh window (False).
    new_rate_hz : float or None
        For 'sample_rate_change': the stream's rate, to re-configure the analysis.
    missing_blocks : float
        For 'stamp_gap': the missing samples in blocks of this block's size.

    """

    kind: str
    detail: str
    drop: bool = False
    new_rate_hz: Optional[float] = None
    missing_blocks: float = 0.0


class StreamChecker:
    """
    Check the time base of consecutive probe blocks: rate, repeats, steps back, gaps.

    Parameters
    ----------
    sample_rate_hz : float
        Expected sample rate [Hz].
    max_gap_samples : float
        Tolerated deviation of a block stamp from the expected next sample time, in
        sample periods.

    """

    def __init__(self, sample_rate_hz: float, max_gap_samples: float = 0.5) -> None:
        """Start without a previous block."""
        self.set_rate(sample_rate_hz)
        self.max_gap_samples = float(max_gap_samples)
        self.prev_stamp_ns: Optional[int] = None
        self.next_ns: Optional[int] = None

    def set_rate(self, sample_rate_hz: float) -> None:
        """Set the expected sample rate [Hz]."""
        self.sample_rate_hz = float(sample_rate_hz)
        self.dt_s = 1.0 / self.sample_rate_hz

    def reset(self) -> None:
        """Forget the previous block: the next one starts the stream afresh."""
        self.prev_stamp_ns = None
        self.next_ns = None

    def check(self, blk: ProbeBlock) -> Optional[StreamFault]:
        """
        Check a decoded block against the expected rate and the previous block.

        Returns
        -------
        StreamFault or None
            None for a good continuation.  A dropped block leaves the state unchanged;
            otherwise the block becomes the reference for the next one.

        """
        n = len(blk)
        if n > 1:
            steps = np.diff(blk.t_offset)
            period = float((blk.t_offset[-1] - blk.t_offset[0]) / (n - 1))
            if np.max(np.abs(steps - period)) > RATE_TOLERANCE * period:
                return StreamFault('nonuniform_sampling', f'sample spacing inside the block '
                                   f'varies from {steps.min():.6g} to {steps.max():.6g} s',
                                   drop=True)
            if abs(period * self.sample_rate_hz - 1.0) > RATE_TOLERANCE:
                rate = 1.0 / period
                detail = (f'block at {rate:.6g} Hz, expected {self.sample_rate_hz:.6g} Hz; '
                          f'analysis re-configured for {rate:.6g} Hz')
                self._accept(blk, 1.0 / rate)
                return StreamFault('sample_rate_change', detail, new_rate_hz=rate)
        fault = None
        if self.next_ns is not None:
            tol_ns = self._tolerance_ns
            diff_ns = blk.stamp_ns - self.next_ns
            if blk.stamp_ns == self.prev_stamp_ns:
                return StreamFault('stamp_repeated', f'block stamp {blk.stamp_ns} ns repeats '
                                   'the previous one; block dropped', drop=True)
            if diff_ns < -tol_ns:
                fault = StreamFault('stamp_backwards', f'block stamp {blk.stamp_ns} ns is '
                                    f'{-diff_ns * 1e-9:.6g} s before the expected '
                                    f'{self.next_ns} ns; window restarted')
            elif diff_ns > tol_ns:
                missing = diff_ns * 1e-9 / (n * self.dt_s)
                fault = StreamFault('stamp_gap', f'{diff_ns * 1e-9:.6g} s of samples missing '
                                    f'(about {missing:.3g} blocks of {n}) before stamp '
                                    f'{blk.stamp_ns} ns; window restarted',
                                    missing_blocks=missing)
        self._accept(blk, self.dt_s)
        return fault

    def continues(self, blk: ProbeBlock) -> bool:
        """Whether a block continues the stream seen so far (True before the first one)."""
        return self.next_ns is None or abs(blk.stamp_ns - self.next_ns) <= self._tolerance_ns

    @property
    def _tolerance_ns(self) -> float:
        # The stamp deviation from the expected next sample that is still a continuation.
        return self.max_gap_samples * self.dt_s * 1e9

    def _accept(self, blk: ProbeBlock, dt_s: float) -> None:
        self.prev_stamp_ns = blk.stamp_ns
        last_ns = blk.stamp_ns + int(round(float(blk.t_offset[-1]) * 1e9))
        self.next_ns = last_ns + int(round(dt_s * 1e9))


#: Relative margin below the limit of the linear range at which a reading counts as
#: clipped: a saturated driver output sits at the limit, up to its float rounding.
CLIP_MARGIN = 1.0e-9


class RangeCheck:
    """
    Find readings clipped at the end of the probes' linear range (a probe NOT OK).

    A proximity probe gapped at the middle of its linear range reads within ±half of it;
    beyond, its driver's output saturates (rotor_monitor.sim.probes), so the reading no
    longer follows the shaft. A block with such samples must not reach an analysis
    window: its orbit, spectrum and kinematics would be those of the clipped signal.

    Parameters
    ----------
    linear_range_m : float
        Linear range of each probe [m] (``probe_linear_range_m`` of the machine).

    """

    def __init__(self, linear_range_m: float) -> None:
        """Take readings at or beyond ±(1 − CLIP_MARGIN) · linear_range_m / 2 as clipped."""
        self.limit_m = 0.5 * float(linear_range_m) * (1.0 - CLIP_MARGIN)

    def check(self, blk: ProbeBlock) -> Optional[StreamFault]:
        """
        Return a 'probe_clipped' fault (block kept out of the windows) or None.

        Parameters
        ----------
        blk : ProbeBlock
            The decoded block (finite readings).

        """
        lim = self.limit_m
        if max(float(np.max(np.abs(blk.x), initial=0.0)),
               float(np.max(np.abs(blk.y), initial=0.0))) < lim:
            return None  # the common case: one pass over each probe
        nx = int(np.count_nonzero(np.abs(blk.x) >= lim))
        ny = int(np.count_nonzero(np.abs(blk.y) >= lim))
        which = ' and '.join(f'{p} {n}' for p, n in (('X', nx), ('Y', ny)) if n)
        return StreamFault('probe_clipped', f'probe readings at the end of the linear range '
                           f'(±{lim * 1e3:.4g} mm): {which} of {len(blk)} samples; the '
                           'block is kept out of the analysis windows (window restarted)')
