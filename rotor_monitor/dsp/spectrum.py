"""
Full (two-sided) spectrum of the shaft orbit, its summary lines, and a cascade.

Scaling convention
------------------
The full spectrum is the DFT of the complex orbit z = x + i y, windowed by w and divided
by Σw (the window's coherent gain), so that an orbit component ``z = A exp(i 2π f t)``
(a circle of radius |A| whirling at f Hz) shows as a line of height |A| at f: f > 0 is
forward whirl (in the rotor's sense of rotation, counterclockwise about +z), f < 0 is
backward whirl.  This is the **0-pk amplitude of each whirl circle**
(:attr:`FullSpectrum.amplitude`).  An elliptical 1X
orbit of forward radius a_f and backward radius a_b shows lines a_f at +1X and a_b at
−1X; its semi-major axis is a_f + a_b and its semi-minor axis |a_f − a_b|.

Commercial full-spectrum plots (e.g. Bently Nevada ADRE / System 1) label the lines
**pk-pk**: each line is the diameter 2|A| of its whirl circle, so that forward + backward
equals the pk-pk major axis of the filtered orbit (:attr:`FullSpectrum.amplitude_pk_pk`).

For noise, E|line|² = 2 σ² Σw² / (Σw)² when x and y carry independent white noise of
variance σ² each; :meth:`FullSpectrum.psd` gives the density normalised so that its sum
times the bin width equals var(x) + var(y).

"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import Deque, Optional, Tuple

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from rotor_monitor.dsp._fft import fft_inplace
from rotor_monitor.dsp._records import fast_init
from rotor_monitor.dsp.windows import make_window


def _band(freqs: np.ndarray, f_lo: float, f_hi: float) -> Tuple[int, int]:
    """Index range [lo, hi) of the ascending bins with f_lo ≤ f ≤ f_hi."""
    return (int(np.searchsorted(freqs, f_lo, side='left')),
            int(np.searchsorted(freqs, f_hi, side='right')))


@nb.njit(cache=True, nogil=True)
def _peak(amp, lo, hi, interp_ok, rho_tab, delta_tab, half, gain_tab):  # pragma: no cover
    """
    Tallest bin in [lo, hi), its offset δ from the neighbour ratio and the gain at δ.

    The same arithmetic as ``np.argmax`` and ``np.interp`` on the tables (compiled:
    two searches per window instead of half a dozen numpy calls).
    """
    k = lo
    for j in range(lo + 1, hi):
        if amp[j] > amp[k]:
            k = j
    a0 = amp[k]
    if not a0 > 0.0:
        return k, a0, 0.0, 1.0
    delta = 0.0
    if interp_ok and 0 < k < amp.size - 1:
        delta = np.interp((amp[k + 1] - amp[k - 1]) / a0, rho_tab, delta_tab)
    gain = np.interp(abs(delta), delta_tab[half:], gain_tab[half:])
    return k, a0, delta, gain


@nb.njit(cache=True, nogil=True)
def _line_in_band(amp, freqs, bin_hz, lo, hi, interp_ok, rho_tab, delta_tab, half,
                  gain_tab):  # pragma: no cover - compiled
    """Return :meth:`FullSpectrumAnalyzer.peak` of the bin range [lo, hi) (compiled)."""
    if hi <= lo:
        return math.nan, math.nan
    k, a0, delta, gain = _peak(amp, lo, hi, interp_ok, rho_tab, delta_tab, half, gain_tab)
    if not a0 > 0.0:
        return math.nan, 0.0
    return freqs[k] + delta * bin_hz, a0 / gain


@nb.njit(cache=True, nogil=True)
def _lines_in_bands(amp, freqs, bin_hz, lo1, hi1, lo2, hi2, interp_ok, rho_tab, delta_tab,
                    half, gain_tab):  # pragma: no cover - compiled
    """Return :func:`_line_in_band` of two bin ranges in one call (f1, a1, f2, a2)."""
    f1, a1 = _line_in_band(amp, freqs, bin_hz, lo1, hi1, interp_ok, rho_tab, delta_tab,
                           half, gain_tab)
    f2, a2 = _line_in_band(amp, freqs, bin_hz, lo2, hi2, interp_ok, rho_tab, delta_tab,
                           half, gain_tab)
    return f1, a1, f2, a2


@fast_init
@dataclass(frozen=True)
class FullSpectrum:
    """
    One full spectrum, frequencies ascending from −fs/2 to just below +fs/2.

    Attributes
    ----------
    freqs_hz : numpy.ndarray
        Bin frequencies [Hz]; negative = backward whirl, positive = forward whirl.
    phasor : numpy.ndarray
        Complex 0-pk phasor per bin (window-corrected DFT / Σw), in the unit of z.
    sample_rate_hz : float
        Sample rate [Hz].
    enbw_bins : float
        Equivalent noise bandwidth of the window in bins, N Σw² / (Σw)².
    amplitude : numpy.ndarray
        0-pk line height per bin, |phasor|: the radius of each whirl circle (computed
        from ``phasor`` when not given).

    """

    freqs_hz: np.ndarray
    phasor: np.ndarray
    sample_rate_hz: float
    enbw_bins: float
    amplitude: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        if self.amplitude is None:
            object.__setattr__(self, 'amplitude', np.abs(self.phasor))

    @property
    def amplitude_pk_pk(self) -> np.ndarray:
        """pk-pk amplitude (whirl-circle diameter) per bin, the commercial convention."""
        return 2.0 * np.abs(self.phasor)

    @property
    def bin_hz(self) -> float:
        """Bin width fs / N [Hz]."""
        return self.sample_rate_hz / self.freqs_hz.size

    def psd(self) -> np.ndarray:
        """
        Two-sided power spectral density of z [unit²/Hz], summing to var(x) + var(y).

        Sum over bins times :attr:`bin_hz` equals the mean of |z|² for white noise.
        """
        return np.abs(self.phasor) ** 2 / (self.enbw_bins * self.bin_hz)

    def peak(self, f_lo_hz: float, f_hi_hz: float) -> Tuple[float, float]:
        """
        Largest line with f_lo ≤ f ≤ f_hi: interpolated frequency [Hz] and 0-pk amplitude.

        The frequency is refined by a parabola through the log amplitudes of the three
        bins around the maximum (exact for a Gaussian, within about 1 % of a bin for a
        Hann window); the amplitude is the tallest bin (scalloping loss up to 15 % with
        Hann; use :meth:`FullSpectrumAnalyzer.line` for the exact height).

        Returns
        -------
        tuple of float
            (frequency, amplitude); (nan, nan) if no bin lies in the band, (nan, 0) if
            the band holds no energy.

        """
        f = self.freqs_hz
        amp = self.amplitude
        lo, hi = _band(f, f_lo_hz, f_hi_hz)
        if hi <= lo:
            return math.nan, math.nan
        k = lo + int(np.argmax(amp[lo:hi]))
        a0 = amp[k]
        if not a0 > 0.0:
            return math.nan, 0.0  # an empty band has no line
        if 0 < k < amp.size - 1 and a0 > 0.0 and amp[k - 1] > 0.0 and amp[k + 1] > 0.0:
            lm, l0, lp = np.log(amp[k - 1]), np.log(a0), np.log(amp[k + 1])
            den = lm - 2.0 * l0 + lp
            delta = 0.5 * (lm - lp) / den if den < 0.0 else 0.0
            delta = min(0.5, max(-0.5, delta))
        else:
            delta = 0.0
        return float(f[k] + delta * self.bin_hz), float(a0)


class FullSpectrumAnalyzer:
    """
    Full spectrum of fixed-length windows with a precomputed window function.

    Parameters
    ----------
    length : int
        Samples per window N.
    sample_rate_hz : float
        Sample rate [Hz].
    window : str
        Window function name (see :func:`rotor_monitor.dsp.windows.make_window`).

    """

    def __init__(self, length: int, sample_rate_hz: float, window: str = 'hann') -> None:
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ValueError(f'sample_rate_hz must be finite and > 0, got {sample_rate_hz!r}')
        self.length = int(length)
        self.sample_rate_hz = float(sample_rate_hz)
        self.window = make_window(window, self.length)
        self.coherent_sum = float(self.window.sum())
        self.enbw_bins = float(self.length * np.sum(self.window ** 2) / self.coherent_sum ** 2)
        self.freqs_hz = np.fft.fftshift(np.fft.fftfreq(self.length, 1.0 / self.sample_rate_hz))
        self._scaled_window = self.window / self.coherent_sum
        # Multiplying by (−1)^k shifts the DFT by N/2 bins, so the FFT comes out in
        # ascending frequency order (−fs/2 first) with no fftshift copy (even N only).
        self._shift = self.length % 2 == 0
        self._fft_weights = self._scaled_window * (
            np.where(np.arange(self.length) % 2 == 0, 1.0, -1.0) if self._shift else 1.0)
        self._t = np.arange(self.length) / self.sample_rate_hz
        # Window response |W(d)| (1 at d = 0) at fractional bin offsets d, and the
        # neighbour ratio ρ(δ) = (|W(1 − δ)| − |W(−1 − δ)|) / |W(δ)| of a line at offset δ,
        # tabulated once to locate lines between bins.
        self._delta = np.linspace(-0.5, 0.5, 201)
        self._half = 100
        k = np.arange(self.length)

        def response(d: np.ndarray) -> np.ndarray:
            return np.abs(np.exp(-2j * math.pi * np.outer(d, k) / self.length)
                          @ self._scaled_window)

        self._gain = response(self._delta)
        self._rho = (response(1.0 - self._delta) - response(-1.0 - self._delta)) / self._gain
        # ρ(δ) must be monotonic to be inverted (true for all WINDOW_NAMES at N ≥ 16).
        self._interp_ok = bool(np.all(np.diff(self._rho) > 0))
        self._bands: dict = {}  # (f_lo, f_hi) → bin range, for the bands asked every window

    def compute(self, x: ArrayLike, y: ArrayLike) -> FullSpectrum:
        """
        Full spectrum of the orbit (x, y), both of length N, in their own unit.

        Raises
        ------
        ValueError
            If the lengths differ from N or the samples are not finite.

        """
        return self._compute(self._complex(x, y))

    def _compute(self, z: np.ndarray) -> FullSpectrum:
        """Full spectrum of a validated complex orbit of length N."""
        return self._compute_weighted(z * self._fft_weights)

    def _compute_weighted(self, zw: np.ndarray) -> FullSpectrum:
        """Full spectrum of z · ``_fft_weights`` (a fresh array the FFT may overwrite)."""
        phasor = fft_inplace(zw)
        if not self._shift:
            phasor = np.fft.fftshift(phasor)
        return FullSpectrum(self.freqs_hz, phasor, self.sample_rate_hz, self.enbw_bins,
                            np.abs(phasor))

    def peak(self, spectrum: FullSpectrum, f_lo_hz: float, f_hi_hz: float
             ) -> Tuple[float, float]:
        """
        Largest line in [f_lo, f_hi]: its frequency [Hz] and 0-pk amplitude, exact for one line.

        The offset δ of the line from the tallest bin is found from the neighbour ratio
        (a₊₁ − a₋₁) / a₀, inverted through this window's tabulated response (computed
        once), and the amplitude is a₀ divided by the response at δ, which removes the
        scalloping loss.  Exact for an isolated line; other lines and noise bias it by
        their leakage.

        Returns
        -------
        tuple of float
            (frequency, amplitude); (nan, nan) if no bin lies in the band, (nan, 0) if
            the band holds no energy.

        """
        lo, hi = self._band_of(spectrum, f_lo_hz, f_hi_hz)
        f, a = _line_in_band(spectrum.amplitude, spectrum.freqs_hz, spectrum.bin_hz, lo, hi,
                             self._interp_ok, self._rho, self._delta, self._half,
                             self._gain)
        return float(f), float(a)

    def _band_of(self, spectrum: FullSpectrum, f_lo_hz: float, f_hi_hz: float
                 ) -> Tuple[int, int]:
        """Bin range of a band (cached for this analyzer's bins, asked every window)."""
        f = spectrum.freqs_hz
        band = self._bands.get((f_lo_hz, f_hi_hz))
        if band is None or f is not self.freqs_hz:
            band = _band(f, f_lo_hz, f_hi_hz)
            if f is self.freqs_hz and len(self._bands) < 16:
                self._bands[(f_lo_hz, f_hi_hz)] = band
        return band

    def _two_band_args(self, band1: Tuple[float, float], band2: Tuple[float, float]
                       ) -> tuple:
        """
        Return the arguments of :func:`_lines_in_bands` after a spectrum's own two.

        For spectra of this analyzer's bins, :meth:`peak` of two bands [Hz] in one
        compiled call is ``_lines_in_bands(spectrum.amplitude, spectrum.freqs_hz,
        *args)``: the bin width, both bin ranges and the window's tabulated response,
        taken once for a caller that asks for the same bands every window.
        """
        f = self.freqs_hz
        return (self.sample_rate_hz / f.size, *_band(f, *band1), *_band(f, *band2),
                self._interp_ok, self._rho, self._delta, self._half, self._gain)

    def line(self, x: ArrayLike, y: ArrayLike, freq_hz: float) -> complex:
        """
        Exact windowed 0-pk phasor of the orbit at any frequency (no scalloping loss).

        The phasor refers to the first sample of the window: for z = A exp(i 2π f t),
        t = k / fs, it returns A (to within the window's leakage of other lines).
        """
        z = self._complex(x, y)
        return complex(np.dot(z * self._scaled_window,
                              np.exp(-2j * math.pi * freq_hz * self._t)))

    def _complex(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.shape != (self.length,) or y.shape != (self.length,):
            raise ValueError(f'full spectrum needs x and y of shape ({self.length},), got '
                             f'{x.shape} and {y.shape}')
        if not (np.isfinite(x).all() and np.isfinite(y).all()):
            raise ValueError('full spectrum: x or y contains NaN or inf')
        return x + 1j * y


def full_spectrum(x: ArrayLike, y: ArrayLike, sample_rate_hz: float,
                  window: str = 'hann') -> FullSpectrum:
    """One-shot full spectrum of the orbit (x, y); see the module docstring for scaling."""
    x = np.asarray(x, dtype=float)
    return FullSpectrumAnalyzer(x.size, sample_rate_hz, window).compute(x, y)


class FullSpectrumCascade:
    """
    A rolling full-spectrum cascade (waterfall) over time and rotor speed.

    Parameters
    ----------
    max_rows : int
        Spectra kept; older rows are dropped first.
    max_freq_hz : float or None
        Keep only bins with |f| ≤ max_freq_hz (None: all bins).

    Notes
    -----
    Rows store the 0-pk amplitude; multiply by 2 for the pk-pk convention.

    """

    def __init__(self, max_rows: int = 200, max_freq_hz: Optional[float] = None) -> None:
        if isinstance(max_rows, bool) or not isinstance(max_rows, (int, np.integer)) or \
                max_rows < 1:
            raise ValueError(f'max_rows must be an integer >= 1, got {max_rows!r}')
        if max_freq_hz is not None and not (math.isfinite(max_freq_hz) and max_freq_hz > 0):
            raise ValueError(f'max_freq_hz must be finite and > 0 or None, got {max_freq_hz!r}')
        self.max_rows = int(max_rows)
        self.max_freq_hz = max_freq_hz
        self._freqs: Optional[np.ndarray] = None
        self._sel: Optional[np.ndarray] = None
        self._rows: Deque[Tuple[float, float, np.ndarray]] = deque(maxlen=self.max_rows)

    def __len__(self) -> int:
        """Return the number of stored spectra."""
        return len(self._rows)

    def add(self, stamp_s: float, speed_hz: float, spectrum: FullSpectrum) -> None:
        """
        Append one spectrum taken at time ``stamp_s`` [s] and rotor speed [Hz].

        Raises
        ------
        ValueError
            If the spectrum's bins differ from those of the first one (a cascade needs
            one frequency axis; call :meth:`clear` after changing the window).

        """
        if self._freqs is None:
            f = spectrum.freqs_hz
            sel = np.ones(f.size, dtype=bool) if self.max_freq_hz is None else (
                np.abs(f) <= self.max_freq_hz)
            self._sel = sel
            self._freqs = f[sel].copy()
        elif spectrum.freqs_hz.size != self._sel.size or not np.array_equal(
                spectrum.freqs_hz[self._sel], self._freqs):
            raise ValueError('cascade: spectrum bins differ from the stored ones; clear() '
                             'the cascade after changing window length or sample rate')
        self._rows.append((float(stamp_s), float(speed_hz),
                           spectrum.amplitude[self._sel].astype(np.float32)))

    def clear(self) -> None:
        """Drop all rows and the frequency axis."""
        self._rows.clear()
        self._freqs = None
        self._sel = None

    @property
    def freqs_hz(self) -> np.ndarray:
        """Frequency axis [Hz] (empty before the first spectrum)."""
        return np.zeros(0) if self._freqs is None else self._freqs

    @property
    def stamps_s(self) -> np.ndarray:
        """Row times [s], oldest first."""
        return np.array([r[0] for r in self._rows])

    @property
    def speeds_hz(self) -> np.ndarray:
        """Rotor speed of each row [Hz]."""
        return np.array([r[1] for r in self._rows])

    @property
    def amplitudes(self) -> np.ndarray:
        """0-pk amplitudes, shape (rows, bins), oldest row first."""
        if not self._rows:
            return np.zeros((0, self.freqs_hz.size), dtype=np.float32)
        return np.vstack([r[2] for r in self._rows])
