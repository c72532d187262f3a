"""
Contact kinematics rebuilt from the probes: R(τ), φ'(τ), V_rel(τ), contact and sticking.

From the shaft orbit (x, y) [m], the keyphasor angle θ and the configured machine
(eccentricity e, natural frequency f_n, clearance R0 = r0/e, contact radius Rd = r_d/e):

    X = x / e,  Y = y / e,  R = sqrt(X² + Y²),  τ = ω2 t  (ω2 = 2π f_n),
    Ω  = dθ/dτ                          (rotor speed, per sample, from the keyphasor)
    φ' = d/dτ of the unwrapped whirl angle atan2(Y, X)
    V_rel = Ω Rd + φ' R

φ' is the least-squares slope of the unwrapped angle over 2k + 1 samples and R the
mean radius over the same samples; k follows the window's ψ rate and the samples per
natural period (:meth:`KinematicsEstimator.half_span`).

Sticking
--------
A sample sticks (rolls without slip, on Σs) when it is in contact and V_rel = 0.  Two
estimators, chosen per window:

* ``'folded'`` (steady full contact, at least ``min_turns`` turns of ψ = θ − φ): the
  sample times folded over ψ give dτ/dψ and so V_rel per ψ bin with a measured noise
  band (:func:`rotor_monitor.dsp.sticking.fold_time_sticking`); the stick intervals
  are extrapolated from the profile's edges.
* ``'threshold'`` (otherwise): samples in contact with |V_rel| < v_stick,

      v_stick = max(k_sigma · σ_V,  rel_floor · Ω Rd),

  runs shorter than ``min_stick`` samples (default: the slope fit's span) dropped and
  slip gaps shorter than ``min_slip`` samples filled.

σ_V, the noise of one V_rel sample, is propagated from the probe noise σ, measured in
every window from the fourth differences of X and Y (σ = 1.4826 · MAD(Δ⁴X) / sqrt(70),
blind to the smooth orbit): σ_V = σ · sqrt(1 / (h² Σ_{|j|≤k} j²) + mean(φ'²) / (2k + 1)).
Every window reports its detection limit, the smallest peak V_rel it tells from
sticking.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from rotor_monitor.core.params import MachineScale
from rotor_monitor.dsp._records import fast_init
from rotor_monitor.dsp.fold_time import _unscale
from rotor_monitor.dsp.folded_profile import FoldedSticking
from rotor_monitor.dsp.kinematics_samples import (_half_span, _kinematics_pass, clean_runs,
                                                  count_crossings, sample_plateau, TWO_PI)
from rotor_monitor.dsp.noise import _MAD4_TO_SIGMA
from rotor_monitor.dsp.savgol import SavitzkyGolay  # noqa: F401 - re-exported
from rotor_monitor.dsp.sticking import (  # noqa: F401 - fold_sticking re-exported
    _fold_time_checked, FLOOR_REL, fold_sticking, fold_time_sticking, LEVEL_RATIO)

__all__ = ['Kinematics', 'KinematicsEstimator', 'SavitzkyGolay']

#: Fewest samples of a window the kinematics accept.
MIN_SAMPLES = 8


@fast_init
@dataclass(frozen=True)
class Kinematics:
    """
    Per-sample contact kinematics of one window and its statistics (nondimensional).

    Attributes
    ----------
    tau : numpy.ndarray
        τ = ω2 (t − t[0]), nondimensional time from the window start.
    r, dphi, vrel, omega : numpy.ndarray
        R, φ', V_rel and the rotor speed Ω per sample.
    contact, stick : numpy.ndarray
        Bool masks: R ≥ R0; in contact and rolling without slip.
    contact_fraction, stick_fraction : float
        Fractions of the window's samples in contact and sticking (the τ_rel estimate).
    crossings : int
        Zero crossings of V_rel without sticking.
    mean_vrel : float
        Mean V_rel over the contact samples (nan without contact).
    omega_mean : float
        Mean rotor speed Ω over the window.
    whirl_speed : float
        Mean whirl speed φ' over the window (net angle swept / duration), signed.
    whirl_hz : float
        The same in Hz, φ' ω2 / 2π: negative = backward whirl.
    whirl_direction : str
        'forward', 'backward' or 'none' (less than half a turn swept in the window).
    noise_sigma : float
        Estimated probe noise σ of X and Y, nondimensional (multiply by e for metres).
    vrel_sigma : float
        Propagated noise σ_V of V_rel.
    stick_threshold : float
        v_stick of the threshold estimator (also reported when the folded one is used).
    stick_method : str
        'folded' or 'threshold' (see the module docstring).
    psi_turns : float
        Turns of the relative angle ψ = θ − φ in the window (relative-angle periods).
    folded : FoldedSticking or None
        The folded-profile details when ``stick_method == 'folded'``.
    half_span : int
        Half-span k of the slope fit of φ' (2k + 1 samples), chosen for this window.
    detection_limit : float
        Smallest peak V_rel of a slip that this window tells from sticking: 3 T1 of the
        folded profile (excursions below it join the stick band) or v_stick of the
        threshold estimator.  A window read as rolling may hide slips below it (and,
        when every sample sticks, a constant slip within the scale tolerance · Ω Rd).
    psi : numpy.ndarray or None
        Unwrapped relative angle ψ = θ − φ per sample [rad].
    r_min, r_max : float
        Smallest and largest R of the window (of ``r``).
    scale_error : float
        The common scale error g of the radii shown by a sticking plateau off 0 (V_rel
        and the sticks are corrected for it); 0.0 when none was seen.
    r_mean : float
        Mean of ``r`` (numpy's sum of it over its length, bit for bit).

    """

    tau: np.ndarray
    r: np.ndarray
    dphi: np.ndarray
    vrel: np.ndarray
    omega: np.ndarray
    contact: np.ndarray
    stick: np.ndarray
    contact_fraction: float
    stick_fraction: float
    crossings: int
    mean_vrel: float
    omega_mean: float
    whirl_speed: float
    whirl_hz: float
    whirl_direction: str
    noise_sigma: float
    vrel_sigma: float
    stick_threshold: float
    stick_method: str = 'threshold'
    psi_turns: float = 0.0
    folded: Optional[FoldedSticking] = None
    half_span: int = 0
    detection_limit: float = math.nan
    psi: Optional[np.ndarray] = None
    r_min: float = math.nan
    r_max: float = math.nan
    scale_error: float = 0.0
    r_mean: float = math.nan


class KinematicsEstimator:
    """
    Rebuild R, φ', V_rel, contact and sticking from probe-derived shaft orbits.

    Parameters
    ----------
    sample_rate_hz : float
        Sample rate [Hz].
    scale : MachineScale
        e and f_n of the machine.
    r0, rd : float
        Nondimensional clearance R0 = r0/e and contact radius Rd = r_d/e.
    sg_window : int or None
        None (default): the slope fit's span adapts per window.  An odd number M fixes
        the half-span at M // 2 (the former Savitzky–Golay window).
    sg_order : int
        Kept for compatibility; unused (the slope fit is linear in the angle).
    k_sigma : float
        Band of both estimators in units of the (per-sample or per-bin) noise.
    rel_floor : float
        v_stick ≥ rel_floor · Ω Rd for the threshold estimator.
    min_stick, min_slip : int
        Threshold estimator: shortest stick run kept (None: max(2, k)) and shortest
        slip gap kept [samples].
    fold_bins : int
        ψ bins of the folded estimator.
    min_turns : float
        Fewest ψ turns for the folded estimator.
    max_fold_residual : float
        Largest steadiness ratio (:attr:`FoldedSticking.residual_ratio`) for which the
        window counts as steady and the folded estimator is used.
    span_bins : float
        Span of the slope fit in ψ bins at the window's ψ rate.
    max_half_span : int
        Largest half-span k [samples].
    departure_exponent, smooth_bins, hysteresis, noise_excess, fold_target_rel,
    max_smooth_bins
        Settings of :func:`rotor_monitor.dsp.sticking.fold_time_sticking`.
    scale_tolerance : float
        Relative uncertainty of the measured radii's scale (the probes' scale factor
        and the stated e; API 670 systems are calibrated to a few per cent): a radius
        down to R0 (1 − scale_tolerance) counts as contact, and the folded estimator
        finds a sticking plateau up to scale_tolerance · Ω Rd off 0 (see
        :func:`rotor_monitor.dsp.sticking.fold_time_sticking`).  0: the scale is exact.

    """

    def __init__(self, sample_rate_hz: float, scale: MachineScale = MachineScale(),
                 r0: float = 1.05, rd: float = 21.0, sg_window: Optional[int] = None,
                 sg_order: int = 3, k_sigma: float = 3.0, rel_floor: float = 0.002,
                 min_stick: Optional[int] = None, min_slip: int = 2, fold_bins: int = 64,
                 min_turns: float = 8.0, max_fold_residual: float = 3.0,
                 span_bins: float = 1.0, max_half_span: int = 64,
                 departure_exponent: float = 1.5, smooth_bins: int = 2,
                 hysteresis: float = 2.0, noise_excess: float = 10.0,
                 fold_target_rel: float = 0.005, max_smooth_bins: int = 4,
                 scale_tolerance: float = 0.0) -> None:
        for name, v in (('sample_rate_hz', sample_rate_hz), ('r0', r0), ('rd', rd),
                        ('k_sigma', k_sigma), ('min_turns', min_turns),
                        ('max_fold_residual', max_fold_residual), ('span_bins', span_bins)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
        if not (math.isfinite(rel_floor) and rel_floor >= 0):
            raise ValueError(f'rel_floor must be finite and >= 0, got {rel_floor!r}')
        if not (isinstance(scale_tolerance, (int, float)) and 0 <= scale_tolerance <= 0.2):
            raise ValueError(f'scale_tolerance must be in [0, 0.2], got {scale_tolerance!r}')
        for name, v, lo in (('min_slip', min_slip, 1), ('fold_bins', fold_bins, 8),
                            ('max_half_span', max_half_span, 1)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f'{name} must be an integer >= {lo}, got {v!r}')
        for name, v in (('sg_window', sg_window), ('min_stick', min_stick)):
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer))
                                  or v < 1):
                raise ValueError(f'{name} must be None or an integer >= 1, got {v!r}')
        self.sample_rate_hz = float(sample_rate_hz)
        self.scale = scale
        self.r0 = float(r0)
        self.rd = float(rd)
        self.k_sigma = float(k_sigma)
        self.rel_floor = float(rel_floor)
        self.min_stick = None if min_stick is None else int(min_stick)
        self.min_slip = int(min_slip)
        self.fold_bins = int(fold_bins)
        self.min_turns = float(min_turns)
        self.max_fold_residual = float(max_fold_residual)
        self.span_bins = float(span_bins)
        self.max_half_span = int(max_half_span)
        self.departure_exponent = float(departure_exponent)
        self.smooth_bins = int(smooth_bins)
        self.hysteresis = float(hysteresis)
        self.noise_excess = float(noise_excess)
        self.fold_target_rel = float(fold_target_rel)
        self.max_smooth_bins = int(max_smooth_bins)
        self.scale_tolerance = float(scale_tolerance)
        # A reading this far below R0 may be contact (scale uncertainty).
        self._r_near = self.r0 * (1.0 - self.scale_tolerance)
        # A fixed span (the former Savitzky–Golay window) when given; else adaptive.
        self.fixed_half_span = None if sg_window is None else max(1, int(sg_window) // 2)
        self.sg_order = int(sg_order)  # kept for compatibility; the slope fit is linear
        self.h = scale.omega2 / self.sample_rate_hz  # sample spacing in τ
        self._tau_cache: dict = {}

    def half_span(self, psi_rate: float) -> int:
        """
        Return the derivative half-span k [samples] for a mean ψ rate [1/τ].

        The 2k + 1 samples of the slope fit cover ``span_bins`` ψ bins of the folded
        profile at the window's mean ψ rate (at least the natural period / bins when
        ψ barely turns): the folding cannot resolve finer detail, and a span of one bin
        is where the fit's noise stops mattering for the bin means (their noise is set
        by the window's τ length, see docs/dsp.md), so the span follows the samples
        per natural period of the machine.
        """
        if self.fixed_half_span is not None:
            return self.fixed_half_span
        return int(_half_span(float(psi_rate), self.span_bins, self.fold_bins, self.h,
                              self.max_half_span))

    def _tau(self, n: int) -> np.ndarray:
        """Return τ of n samples from the window start (cached per length, read-only)."""
        tau = self._tau_cache.get(n)
        if tau is None:
            tau = np.arange(n) * self.h
            tau.flags.writeable = False
            self._tau_cache = {n: tau}
        return tau

    def estimate(self, x_m: ArrayLike, y_m: ArrayLike, phase: ArrayLike) -> Kinematics:
        """
        Estimate the kinematics of one window.

        Parameters
        ----------
        x_m, y_m : array_like
            Shaft orbit in the stator frame [m], 1-D, at least ``sg_window`` samples.
        phase : array_like
            Keyphasor (rotor) angle of every sample [rad], wrapped or not.

        Returns
        -------
        Kinematics

        Raises
        ------
        ValueError
            On mismatched shapes, too few samples, or non-finite values (input or
            overflowing intermediate results).

        """
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        th = np.asarray(phase, dtype=float)
        if not (x.ndim == 1 and x.shape == y.shape == th.shape):
            raise ValueError(f'kinematics: x, y and phase must be 1-D of equal length, got '
                             f'{x.shape}, {y.shape}, {th.shape}')
        n = x.size
        if n < MIN_SAMPLES:
            raise ValueError(f'kinematics: need at least {MIN_SAMPLES} samples, got {n}')
        if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(th).all()):
            raise ValueError('kinematics: x, y or phase contains NaN or inf')
        return self._estimate(x, y, th)

    def _estimate(self, x: np.ndarray, y: np.ndarray, th: np.ndarray) -> Kinematics:
        """Run :meth:`estimate` on validated 1-D float arrays (finite, equal length)."""
        inv_e = 1.0 / self.scale.eccentricity_m
        xy = np.empty((2, x.size))
        with np.errstate(all='ignore'):
            np.multiply(x, inv_e, out=xy[0])
            np.multiply(y, inv_e, out=xy[1])
        return self._estimate_nd(xy, th)

    def _estimate_nd(self, xy: np.ndarray, th: np.ndarray) -> Kinematics:
        """Run :meth:`estimate` on X, Y = (x, y) / e as a C-contiguous (2, n) array."""
        n = xy.shape[1]
        h = self.h
        # φ's steps from consecutive samples (see _angles); no numpy warning can come
        # from the compiled code, so the error state is only needed around numpy
        # arithmetic on values that may overflow.
        (k, s_th, swept, per_sample, mad_x, mad_y, r_min, r_max, r_mean, psi_sum,
         psi_min) = _kinematics_pass(
            th, xy, h, self.rd, self.r0,
            0 if self.fixed_half_span is None else self.fixed_half_span,
            self.span_bins, self.fold_bins, self.max_half_span, max(1, n // 512))
        rows, contact, n_contact, finite, dphi2, omega_mean, vrel_mean = per_sample
        omega, r, dphi, vrel, psi, r_raw = rows  # (views of one array, see _ROWS)
        duration = (n - 1) * h
        # ψ = θ − φ only matters modulo 2π (for the bins); its turns come from the sums
        # of the wrapped steps, its mean rate sets the derivative span.
        turns = abs(s_th - swept) / TWO_PI
        # σ as noise_sigma(xy, stride) of X and Y, combined: in Python floats, the same
        # IEEE operations as numpy's (** 2 is libm's pow in both) without its per-call
        # cost; numpy's IEEE semantics (inf instead of OverflowError) for huge values.
        if mad_x < 1e150 and mad_y < 1e150:
            sx = _MAD4_TO_SIGMA * mad_x
            sy = _MAD4_TO_SIGMA * mad_y
            sigma = math.sqrt(0.5 * (sx ** 2 + sy ** 2))
        else:
            with np.errstate(all='ignore'):
                sig2 = _MAD4_TO_SIGMA * np.array([mad_x, mad_y])
                sigma = float(np.sqrt(0.5 * (sig2[0] ** 2 + sig2[1] ** 2)))
        # Finite sums of R and V_rel are enough to catch inf/NaN from overflow (a
        # finite sum can only turn infinite if the values are absurdly large anyway).
        if not (finite and math.isfinite(omega_mean) and math.isfinite(dphi2)
                and math.isfinite(sigma) and math.isfinite(swept)):
            raise ValueError('kinematics: values too large or degenerate (non-finite '
                             'intermediate results); check the units (metres) of the '
                             'probe signals')
        # σ_V of one sample: the tangential noise σ of the slope fit (Σ j² = k(k+1)(2k+1)/6
        # over each side) and the radial noise σ / sqrt(2k + 1) of R times φ'.
        s2 = k * (k + 1) * (2 * k + 1) / 3.0
        vrel_sigma = sigma * math.sqrt(1.0 / (h * h * s2) + dphi2 / (2 * k + 1))
        thr = max(self.k_sigma * vrel_sigma, self.rel_floor * abs(omega_mean) * self.rd)
        folded = None
        # Every radius within the scale tolerance below R0 but not all above it: the
        # folded estimator may prove contact by finding sticks (a scale error of −g
        # puts R_meas = (1 − g) R below R0 where R is just above it).
        near = n_contact < n and self.scale_tolerance > 0 and r_min >= self._r_near
        if (n_contact == n or near) and turns >= self.min_turns and sigma > 0:
            # The raw radius: the bins average its noise, and smoothing would bias
            # it where R curves (coarse sampling).
            folded, stick = _fold_time_checked(
                psi, r_raw, h, omega_mean, self.rd, sigma, self.fold_bins, self.k_sigma,
                self.hysteresis, LEVEL_RATIO, self.departure_exponent, self.smooth_bins,
                self.noise_excess, self.fold_target_rel, self.max_smooth_bins, FLOOR_REL,
                self.scale_tolerance, psi_sum, psi_min)
            if folded is not None and folded.residual_ratio > self.max_fold_residual:
                folded = None
            if near and folded is not None:
                if folded.tau_rel > 0:  # sticking implies contact: all samples touch
                    contact = np.ones(n, dtype=bool)
                    n_contact = n
                else:  # nothing proves contact: the strict reading stands
                    folded = None
        scale_error = 0.0
        if folded is not None:
            method = 'folded'
            scale_error = folded.scale_error
            stick_fraction = folded.tau_rel
            crossings = int(round(folded.crossings_per_turn * turns))
            limit = folded.detection_limit
        else:
            method = 'threshold'
            with np.errstate(all='ignore'):
                # A stick shorter than the slope fit's span cannot be told apart from a
                # slow crossing, but one that long is kept: nothing shorter is dropped.
                min_stick = self.min_stick if self.min_stick is not None else max(2, k)
                # A sticking plateau off 0 by a scale error (see the folded estimator):
                # V_rel is mapped back as there; it must hold two sticks' worth of
                # samples more than the band about 0.
                level = self.scale_tolerance * abs(omega_mean) * self.rd
                c = (sample_plateau(vrel[contact], thr, level, 2 * min_stick)
                     if level > 0 and n_contact else 0.0)
                if c != 0.0:
                    vrel = _unscale(vrel, c, omega_mean * self.rd)
                    scale_error = -c / (omega_mean * self.rd)
                stick = clean_runs(contact & (np.abs(vrel) < thr), min_stick,
                                   self.min_slip) & contact
                n_stick = int(np.count_nonzero(stick))
                stick_fraction = float(n_stick) / n
                crossings = count_crossings(vrel, thr, stick, contact)
                limit = thr
                if level > 0 and n_stick == n_contact == n:
                    limit = max(limit, level)  # a constant slip that slow reads the same
        whirl_speed = swept / duration if duration > 0 else math.nan
        if abs(swept) < math.pi:
            direction = 'none'
        else:
            direction = 'forward' if swept > 0 else 'backward'
        return Kinematics(
            tau=self._tau(n), r=r, dphi=dphi, vrel=vrel, omega=omega,
            contact=contact, stick=stick, contact_fraction=n_contact / n,
            stick_fraction=stick_fraction, crossings=crossings,
            mean_vrel=(vrel_mean if n_contact == n else
                       float(vrel[contact].mean()) if n_contact else math.nan),
            omega_mean=omega_mean, whirl_speed=whirl_speed,
            whirl_hz=whirl_speed * self.scale.natural_frequency_hz, whirl_direction=direction,
            noise_sigma=sigma, vrel_sigma=vrel_sigma, stick_threshold=thr,
            stick_method=method, psi_turns=turns, folded=folded, half_span=k,
            detection_limit=float(limit), psi=psi, r_min=float(r_min), r_max=float(r_max),
            scale_error=float(scale_error), r_mean=r_mean)
