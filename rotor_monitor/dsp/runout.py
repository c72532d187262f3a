"""
Slow-roll runout compensation: capture the probes' runout waveform, subtract it.

A proximity probe reads the gap to the shaft surface, so a shaft that is not perfectly
round, not concentric with its journal, or electrically non-uniform (mechanical and
electrical runout, "glitch") adds a signal locked to the rotor angle θ.  At slow roll
(a speed far below any resonance, where the dynamic response is negligible) the probes
read that runout alone.  Machinery engineers capture it there, keyphasor-locked and
per probe, and subtract the slow-roll waveform from every later reading (API 670 /
ISO 20816 practice: "slow-roll compensated" orbits and vectors).

:class:`SlowRollCompensator` does this with a least-squares fit of each probe reading
to the harmonics of θ,

    d(θ) ≈ c + Σ_{k=1..K} Re(A_k e^{i k θ}),

accumulated (normal equations) over every window whose keyphasor speed is inside the
slow-roll band, until ``revolutions`` turns have been seen; A_k per probe is the
compensation vector.  Only the harmonics are subtracted by default: the mean c is the
shaft's static position in the clearance (from gravity, alignment, the oil film), which
the rub analysis needs; ``include_dc=True`` subtracts it as well.  The vector can also be
given directly (``from_vector``) or loaded from a file written by :meth:`save`.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import math
import os
from typing import Optional, Sequence, Tuple

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

TWO_PI = 2.0 * math.pi

_jit = nb.njit(cache=True, nogil=True)


@_jit
def _accumulate(px, py, th, k_max, gram, rhs):  # pragma: no cover - compiled
    """
    Add one window to the normal equations of the harmonic fit (in place).

    Basis per sample: 1, cos θ, sin θ, ..., cos Kθ, sin Kθ (cos/sin kθ by the
    angle-addition recursion from cos θ, sin θ).  gram is (2K+1)², rhs (2K+1) × 2.
    """
    m = 2 * k_max + 1
    b = np.empty(m)
    for i in range(th.size):
        c1 = math.cos(th[i])
        s1 = math.sin(th[i])
        b[0] = 1.0
        c = 1.0
        s = 0.0
        for k in range(k_max):
            c, s = c * c1 - s * s1, s * c1 + c * s1
            b[2 * k + 1] = c
            b[2 * k + 2] = s
        for p in range(m):
            bp = b[p]
            rhs[p, 0] += bp * px[i]
            rhs[p, 1] += bp * py[i]
            for q in range(p, m):
                gram[p, q] += bp * b[q]


@_jit
def _subtract(px, py, th, coef, out_x, out_y):  # pragma: no cover - compiled
    """Write probe − Σ_k (a_k cos kθ + b_k sin kθ) [+ c] to out; coef is (2K+1) × 2."""
    k_max = (coef.shape[0] - 1) // 2
    for i in range(th.size):
        c1 = math.cos(th[i])
        s1 = math.sin(th[i])
        rx = coef[0, 0]
        ry = coef[0, 1]
        c = 1.0
        s = 0.0
        for k in range(k_max):
            c, s = c * c1 - s * s1, s * c1 + c * s1
            rx += coef[2 * k + 1, 0] * c + coef[2 * k + 2, 0] * s
            ry += coef[2 * k + 1, 1] * c + coef[2 * k + 2, 1] * s
        out_x[i] = px[i] - rx
        out_y[i] = py[i] - ry


@dataclass(frozen=True)
class RunoutStatus:
    """
    State of the runout compensation reported with every window.

    Attributes
    ----------
    active : bool
        A compensation vector is subtracted from the probes.
    capturing : bool
        This window was inside the slow-roll band and was added to the capture.
    revolutions : float
        Rotor revolutions captured so far (0 for a loaded vector).
    source : str
        'none', 'captured', 'capturing' (not enough revolutions yet) or 'loaded'.
    vector_m : tuple of (complex, complex)
        Per harmonic k = 1..K: the phasors A_k of the X and the Y probe [m]
        (runout = Re(A_k e^{ikθ})); |A_k| is the 0-pk runout, arg A_k its phase.
    offset_m : tuple of float
        Slow-roll mean (c) of the X and Y probe [m]; subtracted only with include_dc.

    """

    active: bool
    capturing: bool
    revolutions: float
    source: str
    vector_m: Tuple[Tuple[complex, complex], ...]
    offset_m: Tuple[float, float]


class SlowRollCompensator:
    """
    Keyphasor-locked slow-roll runout capture and subtraction, per probe.

    Parameters
    ----------
    speed_band_hz : (float, float)
        Rotor speeds [Hz] (from the keyphasor) that count as slow roll; (0, 0) disables
        the capture (a vector can still be loaded).
    harmonics : int
        Harmonics K of θ in the waveform (1X ... KX), 1 to 32.
    revolutions : float
        Revolutions to capture before the compensation becomes active (the fit of K
        harmonics needs a few turns; more average the probe noise).
    include_dc : bool
        Also subtract the slow-roll mean of each probe (the shaft's static position).

    Examples
    --------
    >>> comp = SlowRollCompensator((1.0, 5.0), harmonics=4)
    >>> comp.capture(px, py, phase, speed_hz)          # doctest: +SKIP
    >>> px_c, py_c = comp.apply(px, py, phase)         # doctest: +SKIP

    """

    def __init__(self, speed_band_hz: Sequence[float] = (0.0, 0.0), harmonics: int = 4,
                 revolutions: float = 5.0, include_dc: bool = False) -> None:
        lo, hi = (float(v) for v in speed_band_hz)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
            raise ValueError(f'slow-roll speed band must be 0 <= low <= high [Hz], got '
                             f'{tuple(speed_band_hz)!r}')
        if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or \
                not 1 <= harmonics <= 32:
            raise ValueError(f'runout harmonics must be an integer in [1, 32], got '
                             f'{harmonics!r}')
        if not (math.isfinite(revolutions) and revolutions > 0):
            raise ValueError(f'slow-roll revolutions must be > 0, got {revolutions!r}')
        self.speed_band_hz = (lo, hi)
        self.harmonics = int(harmonics)
        self.revolutions_needed = float(revolutions)
        self.include_dc = bool(include_dc)
        m = 2 * self.harmonics + 1
        self._gram = np.zeros((m, m))
        self._rhs = np.zeros((m, 2))
        self._revs = 0.0
        self._coef: Optional[np.ndarray] = None  # (2K+1) × 2: c, a_1, b_1, ...
        self._source = 'none'
        self._status = None

    @property
    def enabled(self) -> bool:
        """Return whether the slow-roll band is open (high > low)."""
        return self.speed_band_hz[1] > self.speed_band_hz[0]

    @property
    def active(self) -> bool:
        """Return whether a compensation vector is being subtracted."""
        return self._coef is not None

    @property
    def revolutions(self) -> float:
        """Return the revolutions captured so far."""
        return self._revs

    def in_band(self, speed_hz: float) -> bool:
        """Return whether a rotor speed [Hz] is inside the slow-roll band."""
        lo, hi = self.speed_band_hz
        return self.enabled and math.isfinite(speed_hz) and lo <= speed_hz <= hi

    def reset(self) -> None:
        """Drop the captured (or loaded) vector and start a new capture."""
        self._gram[:] = 0.0
        self._rhs[:] = 0.0
        self._revs = 0.0
        self._coef = None
        self._source = 'none'

    def capture(self, probe_x: ArrayLike, probe_y: ArrayLike, phase: ArrayLike,
                speed_hz: float) -> bool:
        """
        Add one window to the capture if its speed is inside the slow-roll band.

        Parameters
        ----------
        probe_x, probe_y : array_like
            Raw probe readings [m] (not compensated).
        phase : array_like
            Keyphasor angle θ per sample [rad].
        speed_hz : float
            Rotor speed of the window [Hz].

        Returns
        -------
        bool
            Whether the window was used.  Once ``revolutions`` turns are in, the fit is
            solved and the compensation is active; later slow-roll windows refine it.

        """
        if not self.in_band(speed_hz) or self._source == 'loaded':
            return False
        px = np.ascontiguousarray(probe_x, dtype=float)
        py = np.ascontiguousarray(probe_y, dtype=float)
        th = np.ascontiguousarray(phase, dtype=float)
        if not (px.shape == py.shape == th.shape and px.ndim == 1 and px.size >= 2):
            raise ValueError('slow-roll capture needs 1-D probe_x, probe_y and phase of '
                             'equal length')
        steps = np.diff(th)
        steps -= TWO_PI * np.round(steps / TWO_PI)
        _accumulate(px, py, th, self.harmonics, self._gram, self._rhs)
        self._revs += abs(float(steps.sum())) / TWO_PI
        if self._revs >= self.revolutions_needed:
            g = np.triu(self._gram) + np.triu(self._gram, 1).T
            try:
                coef = np.linalg.solve(g, self._rhs)
            except np.linalg.LinAlgError:
                return True  # not enough distinct angles yet
            if np.isfinite(coef).all():
                self._coef = coef
                self._source = 'captured'
        else:
            self._source = 'capturing'
        return True

    def apply(self, probe_x: np.ndarray, probe_y: np.ndarray, phase: np.ndarray
              ) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the probe readings minus the runout waveform at their keyphasor angles.

        Without an active vector the inputs are returned unchanged.
        """
        if self._coef is None:
            return probe_x, probe_y
        coef = self._coef if self.include_dc else np.vstack([[0.0, 0.0], self._coef[1:]])
        ox = np.empty(probe_x.shape)
        oy = np.empty(probe_y.shape)
        _subtract(np.ascontiguousarray(probe_x, dtype=float),
                  np.ascontiguousarray(probe_y, dtype=float),
                  np.ascontiguousarray(phase, dtype=float), coef, ox, oy)
        return ox, oy

    def waveform(self, phase: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
        """Return the runout the compensation subtracts at angles ``phase`` (x, y) [m]."""
        th = np.ascontiguousarray(phase, dtype=float).reshape(-1)
        z = np.zeros(th.size)
        rx, ry = self.apply(z, z, th)
        return -rx, -ry

    @property
    def vector_m(self) -> Tuple[Tuple[complex, complex], ...]:
        """Return the phasors A_k of the X and Y probe per harmonic [m] (empty if none)."""
        if self._coef is None:
            return ()
        c = self._coef
        # a cos kθ + b sin kθ = Re((a − i b) e^{ikθ})
        return tuple((complex(c[2 * k + 1, 0], -c[2 * k + 2, 0]),
                      complex(c[2 * k + 1, 1], -c[2 * k + 2, 1]))
                     for k in range(self.harmonics))

    def status(self, capturing: bool = False) -> RunoutStatus:
        """Return the state to report with a window (cached while nothing changes)."""
        key = (capturing, self._revs, self._source, id(self._coef))
        if self._status is not None and self._status[0] == key:
            return self._status[1]
        st = self._make_status(capturing)
        self._status = (key, st)
        return st

    def _make_status(self, capturing: bool) -> RunoutStatus:
        c = self._coef
        off = (0.0, 0.0) if c is None else (float(c[0, 0]), float(c[0, 1]))
        return RunoutStatus(self.active, capturing, self._revs, self._source, self.vector_m,
                            off)

    @classmethod
    def from_vector(cls, vector_m: Sequence[Sequence[complex]],
                    offset_m: Sequence[float] = (0.0, 0.0), include_dc: bool = False
                    ) -> 'SlowRollCompensator':
        """
        Build an active compensator from known phasors (e.g. a slow-roll report).

        Parameters
        ----------
        vector_m : sequence of (complex, complex)
            Per harmonic k = 1..K, the X and Y probe phasors A_k [m]: runout =
            Re(A_k e^{ikθ}) = |A_k| cos(kθ + arg A_k).
        offset_m : (float, float)
            Slow-roll mean per probe [m] (used with include_dc).
        include_dc : bool
            Subtract the offset too.

        """
        vec = [tuple(complex(a) for a in row) for row in vector_m]
        if not vec or any(len(row) != 2 for row in vec):
            raise ValueError('runout vector must be a non-empty sequence of (X, Y) phasor '
                             'pairs, one per harmonic')
        comp = cls(harmonics=len(vec), include_dc=include_dc)
        coef = np.zeros((2 * len(vec) + 1, 2))
        coef[0] = [float(v) for v in offset_m]
        for k, (ax, ay) in enumerate(vec):
            coef[2 * k + 1] = [ax.real, ay.real]
            coef[2 * k + 2] = [-ax.imag, -ay.imag]
        if not np.isfinite(coef).all():
            raise ValueError('runout vector must be finite')
        comp._coef = coef
        comp._source = 'loaded'
        return comp

    def save(self, path: str) -> None:
        """
        Write the active vector as JSON (never over an existing file).

        Format: {"harmonics": K, "include_dc": bool, "offset_m": [cx, cy],
        "vector_m": [[[re, im] of X, [re, im] of Y], ...], "revolutions": n}.
        """
        if self._coef is None:
            raise ValueError('no runout vector to save: capture or load one first')
        if os.path.exists(path):
            raise ValueError(f'{path} exists; not overwriting it')
        data = {'harmonics': self.harmonics, 'include_dc': self.include_dc,
                'offset_m': list(self.status().offset_m), 'revolutions': self._revs,
                'vector_m': [[[a.real, a.imag] for a in row] for row in self.vector_m]}
        with open(path, 'x', encoding='utf-8') as f:
            json.dump(data, f, indent=1)

    @classmethod
    def load(cls, path: str) -> 'SlowRollCompensator':
        """Read a vector written by :meth:`save` (ValueError on a malformed file)."""
        try:
            with open(path, encoding='utf-8') as f:
                data = json.load(f)
            vec = [(complex(*x), complex(*y)) for x, y in data['vector_m']]
            off = [float(v) for v in data.get('offset_m', (0.0, 0.0))]
            dc = bool(data.get('include_dc', False))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f'cannot read the runout vector from {path}: {exc}') from None
        return cls.from_vector(vec, off, dc)
