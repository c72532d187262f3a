"""
The per-window pipeline, with every operator precomputed once.

Probes → shaft orbit → full spectrum, 1X orbit, kinematics, regime and the analytic
check.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.dsp._records import fast_init
from rotor_monitor.dsp.geometry import ProbePair
from rotor_monitor.dsp.kinematics import Kinematics, KinematicsEstimator
from rotor_monitor.dsp.orbit import _ellipse, Ellipse1X, OrbitStats
from rotor_monitor.dsp.orbit_front import _orbit_front, _window_checks
from rotor_monitor.dsp.regime import (_analytic_check, _limits, AnalyticCheck, classify,
                                      regime_statement, RegimeEstimate, RegimeThresholds)
from rotor_monitor.dsp.runout import RunoutStatus, SlowRollCompensator
from rotor_monitor.dsp.spectrum import _lines_in_bands, FullSpectrum, FullSpectrumAnalyzer
from rotor_monitor.dsp.timebase import check_uniform, NS_ROUNDING_S, offsets_from_ns
from rotor_monitor.dsp.windows import SampleWindow, WindowSpec

TWO_PI = 2.0 * math.pi

#: Largest relative deviation of a sample interval from 1 / sample_rate accepted.
DT_TOLERANCE = 0.01

# The times of a window given without them (an empty array, finite).
_NO_TIMES = np.empty(0)


@dataclass(frozen=True)
class AnalyzerConfig:
    """
    Configuration of :class:`WindowAnalyzer`.

    Parameters
    ----------
    sample_rate_hz : float
        Probe sample rate [Hz].
    window : WindowSpec
        Window length, overlap (used by the caller's windowing) and window function.
    probes : ProbePair
        Probe mounting angles.
    scale : MachineScale
        Natural frequency f_n and eccentricity e.
    machine : RotorParams
        β, ζ, γ, μ, R0, Rd of the machine (its ``omega`` is not used: the speed is
        measured from the keyphasor).
    sg_window, sg_order : int
        Deprecated and ignored (the former fixed Savitzky–Golay window of the
        kinematics); the slope fit of the whirl angle now tunes its span per window,
        see ``span_bins`` and ``derivative_half_span``.
    span_bins : float
        Span of the slope fit of φ' in ψ bins of the folded profile at the window's ψ
        rate (1: one bin; the span in samples follows the samples per natural period).
    derivative_half_span : int or None
        Fixed half-span k [samples] of the slope fit (2k + 1 samples) instead of the
        adaptive one; None (default) adapts it per window.
    fold_bins : int
        ψ bins of the folded sticking estimator.
    k_sigma, rel_floor : float
        Sticking threshold v_stick = max(k_sigma σ_V, rel_floor Ω Rd).
    scale_tolerance : float
        Relative uncertainty of the radii's scale: the probes' scale factor (the
        gain calibration) and the stated e.  A common error g of it moves the sticks'
        V_rel plateau to −g Ω Rd; the folded estimator looks for it within this
        tolerance and corrects for it, and radii down to R0 (1 − tolerance) count as
        contact (:class:`rotor_monitor.dsp.kinematics.KinematicsEstimator`).
    thresholds : RegimeThresholds
        Regime decision thresholds.
    min_line_hz : float
        Lines closer to 0 Hz than this are ignored when looking for the dominant
        backward/forward line (the DC offset of the orbit and its window leakage).
    slow_roll_min_hz, slow_roll_max_hz : float
        Rotor speed band [Hz] in which the slow-roll runout waveform is captured
        (:class:`rotor_monitor.dsp.runout.SlowRollCompensator`); equal values (the
        default 0, 0) disable the capture.
    runout_harmonics : int
        Harmonics 1X ... KX of the runout waveform.
    slow_roll_revolutions : float
        Revolutions captured before the compensation becomes active.
    runout_include_dc : bool
        Also subtract the slow-roll mean of each probe (normally kept: it is the
        shaft's static position in the clearance).

    """

    sample_rate_hz: float = 10000.0
    window: WindowSpec = field(default_factory=WindowSpec)
    probes: ProbePair = field(default_factory=ProbePair)
    scale: MachineScale = field(default_factory=MachineScale)
    machine: RotorParams = field(default_factory=RotorParams)
    sg_window: int = 7
    sg_order: int = 3
    span_bins: float = 1.0
    derivative_half_span: Optional[int] = None
    fold_bins: int = 64
    departure_exponent: float = 1.5
    smooth_bins: int = 2
    fold_hysteresis: float = 2.0
    fold_target_rel: float = 0.005
    max_smooth_bins: int = 4
    k_sigma: float = 3.0
    rel_floor: float = 0.002
    scale_tolerance: float = 0.02
    thresholds: RegimeThresholds = field(default_factory=RegimeThresholds)
    min_line_hz: float = 5.0
    slow_roll_min_hz: float = 0.0
    slow_roll_max_hz: float = 0.0
    runout_harmonics: int = 4
    slow_roll_revolutions: float = 5.0
    runout_include_dc: bool = False


@fast_init
@dataclass(frozen=True)
class SpectrumLines:
    """
    The summary lines of one full spectrum (0-pk amplitudes in metres).

    Attributes
    ----------
    speed_hz : float
        Rotor speed from the keyphasor [Hz] (the 1X frequency).
    forward_1x : float
        Forward 1X amplitude (radius of the forward 1X circle) [m].
    backward_1x : float
        Backward 1X amplitude (−1X line) [m].
    backward_hz, backward_amp : float
        Frequency (negative) [Hz] and amplitude [m] of the dominant backward line.
    forward_hz, forward_amp : float
        Frequency [Hz] and amplitude [m] of the dominant forward line.
    backward_to_1x : float
        backward_amp / forward_1x (inf if the forward 1X vanishes, nan if either is
        undefined, e.g. a stopped rotor).

    """

    speed_hz: float
    forward_1x: float
    backward_1x: float
    backward_hz: float
    backward_amp: float
    forward_hz: float
    forward_amp: float
    backward_to_1x: float


@fast_init
@dataclass(frozen=True)
class WindowResult:
    """
    Everything estimated from one window.

    Attributes
    ----------
    stamp_s : float
        Time of the window's first sample [s].
    duration_s : float
        Window duration [s].
    x_m, y_m : numpy.ndarray
        Unfiltered shaft orbit [m] in the stator frame.
    spectrum : FullSpectrum
        Full spectrum of the orbit [m, 0-pk].
    lines : SpectrumLines
        Forward 1X, dominant backward line and their ratio.
    ellipse : Ellipse1X
        1X ellipse [m] from synchronous demodulation with the keyphasor.
    orbit : OrbitStats
        Radius of the (unfiltered, 1X and all) orbit against the clearance [m], from the
        span-averaged R of the kinematics (2k + 1 samples), which removes probe noise only.
    kinematics : Kinematics
        R, φ', V_rel, contact/stick masks and fractions (nondimensional).
    regime : RegimeEstimate
        Estimated regime with confidence.
    analytic : AnalyticCheck
        Ω/Ω_c, μ_lim, rolling possible/observed, disagreement.
    runout : RunoutStatus or None
        Whether a slow-roll runout vector was subtracted, and the vector.
    stamp_ns : int or None
        Time of the window's first sample [ns] when the window came with integer
        nanosecond stamps (:meth:`WindowAnalyzer.analyze_window`).
    detection_limit_m_s : float
        Smallest peak slip speed [m/s] this window tells from sticking (see
        :attr:`Kinematics.detection_limit`).
    detection_limit_rel : float
        The same as a fraction of the rolling speed Ω Rd (ω r_d).

    """

    stamp_s: float
    duration_s: float
    x_m: np.ndarray
    y_m: np.ndarray
    spectrum: FullSpectrum
    lines: SpectrumLines
    ellipse: Ellipse1X
    orbit: OrbitStats
    kinematics: Kinematics
    regime: RegimeEstimate
    analytic: AnalyticCheck
    runout: Optional[RunoutStatus] = None
    stamp_ns: Optional[int] = None
    detection_limit_m_s: float = math.nan
    detection_limit_rel: float = math.nan

    @property
    def omega(self) -> float:
        """Measured nondimensional rotor speed Ω (window mean)."""
        return self.kinematics.omega_mean

    @property
    def statement(self) -> str:
        """
        Return the regime in words, with what the data cannot exclude.

        A window read as rolling (or with sticking) says how small a slip could hide
        in its noise: "pure rolling; slips below 2.4 mm/s (0.3 % of ω r_d) cannot be
        excluded".
        """
        return regime_statement(self.regime.regime, self.detection_limit_m_s,
                                self.detection_limit_rel)


class WindowAnalyzer:
    """
    Analyse fixed-length windows of probe samples; all operators are built once.

    Parameters
    ----------
    config : AnalyzerConfig
        Sample rate, window, probes, machine and estimator settings.

    Examples
    --------
    >>> an = WindowAnalyzer(AnalyzerConfig())
    >>> res = an.analyze(t, probe_x, probe_y, phase)   # doctest: +SKIP
    >>> res.regime.regime, res.kinematics.stick_fraction, res.lines.backward_hz

    """

    def __init__(self, config: AnalyzerConfig = AnalyzerConfig(),
                 runout: Optional[SlowRollCompensator] = None) -> None:
        self.config = config
        #: The runout compensation (shared with the caller when given: capture it on
        #: one analyzer, or load it, and use it on others).
        self.runout = runout if runout is not None else SlowRollCompensator(
            (config.slow_roll_min_hz, config.slow_roll_max_hz), config.runout_harmonics,
            config.slow_roll_revolutions, config.runout_include_dc)
        n = config.window.length
        self.length = n
        self.spectrum = FullSpectrumAnalyzer(n, config.sample_rate_hz, config.window.window)
        self.kinematics = KinematicsEstimator(
            config.sample_rate_hz, config.scale, config.machine.r0, config.machine.rd,
            (None if config.derivative_half_span is None
             else 2 * config.derivative_half_span + 1), 3, config.k_sigma,
            config.rel_floor, fold_bins=config.fold_bins, span_bins=config.span_bins,
            departure_exponent=config.departure_exponent, smooth_bins=config.smooth_bins,
            hysteresis=config.fold_hysteresis, fold_target_rel=config.fold_target_rel,
            max_smooth_bins=config.max_smooth_bins, scale_tolerance=config.scale_tolerance)
        self._inv = config.probes.inverse
        self._dt = 1.0 / config.sample_rate_hz
        self._weights = self.spectrum.window
        # μ_lim and Ω_c of the configured machine, for the analytic check of every window.
        self._mu_lim, self._omega_c = _limits(config.machine)
        # The arguments of the line search in the backward and forward bands, which do
        # not change from window to window.
        fs = config.sample_rate_hz
        lo = config.min_line_hz
        self._line_args = self.spectrum._two_band_args((-0.5 * fs, -lo), (lo, 0.5 * fs))

    def analyze_window(self, window: SampleWindow) -> WindowResult:
        """
        Analyse a window cut by :class:`SlidingWindows` with its exact time base.

        Uses the window's integer nanosecond start ``t0_ns`` and its offsets ``t_rel``
        (never float epoch seconds), so the sample-time check holds at any rate up to
        1e7 Hz with epoch stamps; ``WindowResult.stamp_ns`` is exact.
        """
        if window.t0_ns is None or window.t_rel is None:
            return self.analyze(window.t, window.probe_x, window.probe_y, window.phase)
        return self.analyze(window.t_rel, window.probe_x, window.probe_y, window.phase,
                            t0_ns=window.t0_ns)

    def analyze(self, t: Optional[ArrayLike], probe_x: ArrayLike, probe_y: ArrayLike,
                phase: ArrayLike, t0_ns: Optional[int] = None) -> WindowResult:
        """
        Analyse one window.

        Parameters
        ----------
        t : array_like or None
            Sample times, checked for uniform spacing at the configured rate (a gap or
            a wrong rate raises): float seconds (relative ones, or epoch seconds at low
            rates only: float64 epoch seconds resolve ~0.24 µs), or integer
            nanosecond stamps (any rate; e.g. ``header.stamp`` + offsets).  With
            ``t0_ns``: float seconds after t0_ns.  None: the window starts at 0 s.
        probe_x, probe_y : array_like
            Probe readings [m], length ``config.window.length``.
        phase : array_like
            Keyphasor angle [rad].
        t0_ns : int, optional
            Integer nanosecond stamp that ``t`` (float) is relative to, or that
            integer ``t`` is added to; gives ``WindowResult.stamp_ns``.

        Returns
        -------
        WindowResult

        Raises
        ------
        ValueError
            On a wrong length, non-finite samples, non-uniform or wrongly spaced times,
            or values so large that intermediate results overflow.  The message names
            the problem; a caller that must keep running reports it and goes on.

        """
        n = self.length
        dx = np.asarray(probe_x, dtype=float)
        dy = np.asarray(probe_y, dtype=float)
        th = np.asarray(phase, dtype=float)
        shape = (n,)
        if dx.shape != shape or dy.shape != shape or th.shape != shape:
            raise ValueError(f'window analysis needs probe_x, probe_y and phase of shape '
                             f'({n},), got {[a.shape for a in (dx, dy, th)]}')
        stamp = 0.0
        stamp_ns = None if t0_ns is None else int(t0_ns)
        t_rel = None
        if t is not None:
            t = np.asarray(t)
            if t.dtype.kind not in 'iu':
                t_rel = np.asarray(t, dtype=float)
        # The samples, the float times and the range of θ checked in one pass; the
        # errors are raised in the order of the tests.
        finite, th_min, th_max, t_ok, t_err = _window_checks(
            dx, dy, th, t_rel if t_rel is not None and t_rel.shape == (n,) else _NO_TIMES,
            self._dt)
        if not finite:
            raise ValueError('window analysis: probe_x, probe_y or phase contains NaN or inf')
        if t is not None:
            if t.dtype.kind in 'iu':
                # Integer nanosecond stamps: differences are exact; each stamp is
                # rounded to the nanosecond.
                if t.shape != (n,):
                    raise ValueError(f'window analysis: t must have shape ({n},), got '
                                     f'{t.shape}')
                stamp_ns = int(t[0]) if stamp_ns is None else stamp_ns + int(t[0])
                t_rel = offsets_from_ns(t)
                problem = check_uniform(t_rel, self.config.sample_rate_hz, DT_TOLERANCE,
                                        NS_ROUNDING_S)
            else:
                if t_rel.shape != (n,) or not t_ok:
                    raise ValueError(f'window analysis: t must be finite with shape ({n},), '
                                     f'got {t_rel.shape}')
                if stamp_ns is None:
                    stamp = float(t_rel[0])
                # check_uniform's test on the step error of the pass above (it is
                # called for its message only).
                problem = (None if math.isnan(t_err) or t_err <= DT_TOLERANCE * self._dt
                           else check_uniform(t_rel, self.config.sample_rate_hz,
                                              DT_TOLERANCE))
            if problem is not None:
                raise ValueError(f'window analysis: {problem}')
            if stamp_ns is not None and t.dtype.kind not in 'iu':
                stamp_ns += int(round(float(t_rel[0]) * 1e9))
        if stamp_ns is not None:
            stamp = stamp_ns * 1e-9
        capturing = False
        comp = self.runout
        if comp.enabled:
            steps = np.diff(th)
            steps -= TWO_PI * np.round(steps * (1.0 / TWO_PI))
            speed = float(steps.sum()) * self.config.sample_rate_hz / (TWO_PI * max(n - 1, 1))
            capturing = comp.capture(dx, dy, th, speed)
        if comp.active:
            dx, dy = comp.apply(dx, dy, th)
        e = self.config.scale.eccentricity_m
        # The 1X basis in float32: cos/sin are an order of magnitude cheaper and good
        # to ~1e-7, far below the probe noise; wrap first so the angle keeps its precision.
        th32 = (th if -TWO_PI <= th_min and th_max <= 2 * TWO_PI
                else np.mod(th, TWO_PI)).astype(np.float32)
        x, y, xy, zw, ok_1x, af, ab, c0 = _orbit_front(
            dx, dy, self._inv, 1.0 / e, self.spectrum._fft_weights, np.cos(th32),
            np.sin(th32), self._weights)
        kin = self.kinematics._estimate_nd(xy, th)
        spec = self.spectrum._compute_weighted(zw)
        ell = _ellipse(ok_1x, af, ab, c0)
        f1 = ell.forward_radius
        b1 = ell.backward_radius
        # Radius of the orbit from the kinematics' (lightly smoothed) R: the same
        # unfiltered orbit, without recomputing the radius of the noisy samples.
        r0 = self.config.machine.r0 * e
        r_max = kin.r_max * e
        ost = OrbitStats(kin.r_min * e, kin.r_mean * e, r_max, r0, r_max / r0,
                         kin.contact_fraction)
        speed_hz = kin.omega_mean * self.config.scale.natural_frequency_hz
        # The dominant backward and forward lines, and the backward line against 1X.
        b_hz, b_amp, f_hz, f_amp = _lines_in_bands(spec.amplitude, spec.freqs_hz,
                                                   *self._line_args)
        if math.isnan(f1) or math.isnan(b_amp):
            ratio = math.nan
        else:
            ratio = b_amp / f1 if f1 > 0 else math.inf
        lines = SpectrumLines(float(speed_hz), f1, b1, b_hz, b_amp, f_hz, f_amp, ratio)
        reg = classify(kin, self.config.thresholds)
        chk = _analytic_check(self.config.machine, self._mu_lim, self._omega_c, kin.omega_mean,
                              reg.regime)
        v_unit = e * self.config.scale.omega2  # V_rel = 1 in m/s
        roll = abs(kin.omega_mean) * self.config.machine.rd
        lim = kin.detection_limit
        return WindowResult(stamp, n * self._dt, x, y, spec, lines, ell, ost, kin, reg, chk,
                            comp.status(capturing), stamp_ns, lim * v_unit,
                            lim / roll if roll > 0 else math.nan)
