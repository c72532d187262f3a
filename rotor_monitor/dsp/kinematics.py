"""
Contact kinematics rebuilt from the probes: R(τ), φ'(τ), V_rel(τ), contact and sticking.

From the shaft orbit (x, y) [m], the keyphasor angle θ and the configured machine
(eccentricity e, natural frequency f_n, clearance R0 = r0/e, contact radius Rd = r_d/e):

    X = x / e,  Y = y / e,  R = sqrt(X² + Y²),  τ = ω2 t  (ω2 = 2π f_n),
    Ω  = dθ/dτ                          (rotor speed, per sample, from the keyphasor)
    φ' = (X Y' − Y X') / R²             (whirl speed, ' = d/dτ)
    V_rel = Ω Rd + φ' R = Ω Rd + (X Y' − Y X') / R

X, Y and their derivatives come from Savitzky–Golay filters whose coefficients are
computed once (:class:`SavitzkyGolay`), so each window costs a few correlations.

Sticking
--------
A sample sticks (rolls without slip, on Σs) when it is in contact and V_rel = 0.  Two
estimators, chosen per window:

* ``'folded'`` (steady full contact, at least ``min_turns`` turns of ψ = θ − φ): V_rel is
  averaged over ψ bins and the stick intervals are extrapolated from the profile's edges
  (:func:`rotor_monitor.dsp.sticking.fold_sticking`); accurate to about ±0.03 in τ_rel at
  the default 1 µm probe noise.
* ``'threshold'`` (otherwise): samples in contact with |V_rel| < v_stick,

      v_stick = max(k_sigma · σ_V,  rel_floor · Ω Rd),

  runs shorter than ``min_stick`` samples dropped and slip gaps shorter than
  ``min_slip`` samples filled.  Coarser: the departure from a stick is gradual, so a
  band of k_sigma σ_V delays it.

σ_V, the noise of one V_rel sample, is propagated from the probe noise σ, measured in
every window from the fourth differences of X and Y (σ = 1.4826 · MAD(Δ⁴X) / sqrt(70),
blind to the smooth orbit): σ_V = σ · sqrt(‖c'‖² + 2 mean(φ'²)), ‖c'‖ the norm of the SG
derivative operator in d/dτ.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from rotor_monitor.core.params import MachineScale
from rotor_monitor.dsp.savgol import SavitzkyGolay
from rotor_monitor.dsp.sticking import _stick_mask, fold_sticking, FoldedSticking

__all__ = ['clean_runs', 'count_crossings', 'Kinematics', 'KinematicsEstimator', 'noise_sigma',
           'SavitzkyGolay', 'unwrap']

TWO_PI = 2.0 * math.pi

#: Factor from the MAD of a 4th difference of white noise to its σ: 1.4826 / sqrt(70).
_MAD4_TO_SIGMA = 1.482602218505602 / math.sqrt(70.0)

# The per-sample arithmetic of a window, compiled into one pass: the same scalar
# operations in the same order as the numpy expressions they replace (no fast-math, so
# no reassociation or fused multiply-adds), hence bit-identical results.  Reductions
# whose numpy order (pairwise sums, BLAS dots) matters for the results stay in numpy.
_jit = nb.njit(cache=True, nogil=True)
_INV_TWO_PI = 1.0 / TWO_PI


@_jit
def _per_sample(xs, ys, xd, yd, th, phi, h, half_inv_h, rd, r0):  # pragma: no cover
    """
    Return the per-sample kinematics of one window (compiled).

    Returns (dth, dphi_steps, omega, r, dphi, vrel, psi, contact, n_contact, finite):
    the wrapped keyphasor and whirl-angle steps, Ω, R, φ', V_rel, ψ = θ − φ, the
    contact mask R ≥ R0 and its count, and whether Σ R and Σ V_rel are finite.
    """
    n = xs.size
    dth = np.empty(n - 1)
    dps = np.empty(n - 1)
    for i in range(n - 1):
        d = th[i + 1] - th[i]
        dth[i] = d - TWO_PI * np.rint(d * _INV_TWO_PI)
        d = phi[i + 1] - phi[i]
        dps[i] = d - TWO_PI * np.rint(d * _INV_TWO_PI)
    omega = np.empty(n)
    r = np.empty(n)
    dphi = np.empty(n)
    vrel = np.empty(n)
    psi = np.empty(n)
    contact = np.empty(n, np.bool_)
    n_contact = 0
    r_sum = 0.0
    v_sum = 0.0
    for i in range(n):
        if i == 0:
            om = dth[0] / h
        elif i == n - 1:
            om = dth[n - 2] / h
        else:
            om = (dth[i - 1] + dth[i]) * half_inv_h
        omega[i] = om
        x = xs[i]
        y = ys[i]
        r2 = x * x + y * y
        ri = math.sqrt(r2)
        cross = x * yd[i] - y * xd[i]
        # np.maximum(., 1e-300): NaN propagates.
        dphi[i] = cross / (1e-300 if r2 < 1e-300 else r2)
        v = cross / (1e-300 if ri < 1e-300 else ri) + om * rd
        vrel[i] = v
        r[i] = ri
        psi[i] = th[i] - phi[i]
        c = ri >= r0
        contact[i] = c
        n_contact += c
        r_sum += ri
        v_sum += v
    finite = math.isfinite(r_sum) and math.isfinite(v_sum)
    return dth, dps, omega, r, dphi, vrel, psi, contact, n_contact, finite


@_jit
def _mad4(a, stride):  # pragma: no cover - compiled
    """Return the middle order statistic of |Δ⁴a| (every stride-th) per row of a 2-D a."""
    rows, n = a.shape
    m = (n - 4 + stride - 1) // stride
    out = np.empty(rows)
    d4 = np.empty(m)
    for j in range(rows):
        for i in range(m):
            k = i * stride
            d4[i] = abs(a[j, k + 4] - 4.0 * a[j, k + 3] + 6.0 * a[j, k + 2]
                        - 4.0 * a[j, k + 1] + a[j, k])
        out[j] = np.partition(d4, m // 2)[m // 2]
    return out


def unwrap(p: np.ndarray) -> np.ndarray:
    """
    Unwrap an angle sequence (like numpy.unwrap with the default period 2π, but faster).

    Steps larger than π are taken as wraps of ±2π.
    """
    p = np.asarray(p, dtype=float)
    d = np.diff(p)
    d -= TWO_PI * np.round(d * (1.0 / TWO_PI))
    out = np.empty_like(p)
    out[0] = p[0]
    np.cumsum(d, out=out[1:])
    out[1:] += p[0]
    return out


def noise_sigma(a: np.ndarray, stride: int = 1) -> np.ndarray:
    """
    Robust σ of white noise on a smooth, well-sampled signal (MAD of 4th differences).

    A sinusoid with P samples per cycle and amplitude A contributes about A (2π/P)⁴ to a
    4th difference, far below the noise for P ≳ 20; isolated kinks and spikes barely move
    the median.

    Parameters
    ----------
    a : numpy.ndarray
        Samples along the last axis, shape (..., n).
    stride : int
        Use every ``stride``-th fourth difference for the median (cheaper; the MAD of
        n / stride values is still within a few per cent for n / stride ≳ 500).

    Returns
    -------
    numpy.ndarray or float
        σ per row (0 for fewer than 5 samples).

    """
    a = np.asarray(a, dtype=float)
    if a.shape[-1] < 5:
        return np.zeros(a.shape[:-1]) if a.ndim > 1 else 0.0
    n = a.shape[-1]
    s = slice(0, n - 4, stride)

    def at(k: int) -> np.ndarray:
        return a[..., k:n - 4 + k:stride]

    d4 = np.abs(at(4) - 4.0 * at(3) + 6.0 * at(2) - 4.0 * at(1) + a[..., s])
    # The middle order statistic (np.partition is much cheaper than np.median here).
    k = d4.shape[-1] // 2
    out = _MAD4_TO_SIGMA * np.partition(d4, k, axis=-1)[..., k]
    return float(out) if a.ndim == 1 else out


def _runs(mask: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in a 1-D bool array."""
    d = np.diff(np.concatenate(([0], mask.view(np.int8), [0])))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def clean_runs(mask: np.ndarray, min_true: int, min_false: int) -> np.ndarray:
    """
    Fill short False gaps between True runs, then drop short True runs.

    Gaps shorter than ``min_false`` samples are filled, then True runs shorter than
    ``min_true`` are dropped.  Gaps at the ends of the array are kept.
    """
    mask = np.asarray(mask, dtype=bool).copy()
    if mask.size == 0:
        return mask
    if min_false > 1:
        starts, ends = _runs(~mask)
        for s, e in zip(starts, ends):
            if s > 0 and e < mask.size and e - s < min_false:
                mask[s:e] = True
    if min_true > 1:
        starts, ends = _runs(mask)
        for s, e in zip(starts, ends):
            if e - s < min_true:
                mask[s:e] = False
    return mask


def count_crossings(vrel: np.ndarray, band: float, stick: np.ndarray,
                    valid: np.ndarray) -> int:
    """
    Count zero crossings of V_rel that do not stick.

    A crossing is a change between V_rel > band and V_rel < −band with only samples
    inside the band (not sticking) between; passing through a stick run, or out of
    contact (``valid`` False), does not count.
    """
    lab = np.where(stick | ~valid, 2, np.where(vrel > band, 1, np.where(vrel < -band, -1, 0)))
    seq = lab[lab != 0]
    if seq.size < 2:
        return 0
    a, b = seq[:-1], seq[1:]
    return int(np.count_nonzero((a * b) == -1))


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
    sg_window : int
        Savitzky–Golay window (odd number of samples).  Short, because the stick
        arrival is a kink that a long window smears; the folding averages the noise.
    sg_order : int
        Savitzky–Golay polynomial order (3: no derivative bias on a ~100 samples/cycle
        whirl, unlike order 1–2 whose bias would shift V_rel by a few tenths).
    k_sigma : float
        Band of both estimators in units of the (per-sample or per-bin) noise.
    rel_floor : float
        v_stick ≥ rel_floor · Ω Rd for the threshold estimator.
    min_stick, min_slip : int
        Threshold estimator: shortest stick run kept and shortest slip gap kept
        [samples].
    fold_bins : int
        ψ bins of the folded estimator.
    min_turns : float
        Fewest ψ turns for the folded estimator.
    max_fold_residual : float
        Largest residual ratio (RMS of V_rel about its bin mean over σ_V) for which the
        window counts as steady and the folded estimator is used.

    """

    def __init__(self, sample_rate_hz: float, scale: MachineScale = MachineScale(),
                 r0: float = 1.05, rd: float = 21.0, sg_window: int = 7, sg_order: int = 3,
                 k_sigma: float = 4.0, rel_floor: float = 0.002, min_stick: int = 8,
                 min_slip: int = 3, fold_bins: int = 64, min_turns: float = 8.0,
                 max_fold_residual: float = 3.0) -> None:
        for name, v in (('sample_rate_hz', sample_rate_hz), ('r0', r0), ('rd', rd),
                        ('k_sigma', k_sigma), ('min_turns', min_turns),
                        ('max_fold_residual', max_fold_residual)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
        if not (math.isfinite(rel_floor) and rel_floor >= 0):
            raise ValueError(f'rel_floor must be finite and >= 0, got {rel_floor!r}')
        for name, v, lo in (('min_stick', min_stick, 1), ('min_slip', min_slip, 1),
                            ('fold_bins', fold_bins, 8)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f'{name} must be an integer >= {lo}, got {v!r}')
        self.sample_rate_hz = float(sample_rate_hz)
        self.scale = scale
        self.r0 = float(r0)
        self.rd = float(rd)
        self.k_sigma = float(k_sigma)
        self.rel_floor = float(rel_floor)
        self.min_stick = int(min_stick)
        self.min_slip = int(min_slip)
        self.fold_bins = int(fold_bins)
        self.min_turns = float(min_turns)
        self.max_fold_residual = float(max_fold_residual)
        self.h = scale.omega2 / self.sample_rate_hz  # sample spacing in τ
        self.sg = SavitzkyGolay(sg_window, sg_order, delta=self.h)
        self._tau_cache: dict = {}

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
        if n < self.sg.window_length:
            raise ValueError(f'kinematics: need at least {self.sg.window_length} samples, '
                             f'got {n}')
        if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(th).all()):
            raise ValueError('kinematics: x, y or phase contains NaN or inf')
        return self._estimate(x, y, th)

    def _estimate(self, x: np.ndarray, y: np.ndarray, th: np.ndarray) -> Kinematics:
        """Run :meth:`estimate` on validated 1-D float arrays (finite, equal length)."""
        n = x.size
        inv_e = 1.0 / self.scale.eccentricity_m
        with np.errstate(all='ignore'):
            xy = np.empty((2, n))
            np.multiply(x, inv_e, out=xy[0])
            np.multiply(y, inv_e, out=xy[1])
            sm = self.sg.apply(xy, 0)
            dv = self.sg.apply(xy, 1)
            xs, ys = sm[0], sm[1]
            # float32 atan2 is ~5x cheaper and exact to ~1e-7 rad, far below the noise
            # (σ/R ~ 1e-3 rad); the steps are summed in float64.
            phi = np.arctan2(ys.astype(np.float32), xs.astype(np.float32)).astype(float)
            # Per sample, in one compiled pass: the wrapped steps of θ and φ; Ω = dθ/dτ
            # from central differences of the keyphasor steps (exact for a phase that is
            # quadratic in time, i.e. constant acceleration); R; φ' = (X Y' − Y X') / R²
            # and V_rel = Ω Rd + (X Y' − Y X') / R, with R² and R floored at 1e-300 so
            # that φ' = 0 at the centre (R = 0, e.g. a shaft at rest) instead of 0/0;
            # ψ = θ − φ; the contact mask.
            dth, dps, omega, r, dphi, vrel, psi, contact, n_contact, finite = _per_sample(
                xs, ys, dv[0], dv[1], th, phi, self.h, 0.5 / self.h, self.rd, self.r0)
            sig2 = (_MAD4_TO_SIGMA * _mad4(xy, max(1, n // 512)) if n >= 5
                    else np.zeros(2))  # as noise_sigma(xy, stride)
            sigma = float(np.sqrt(0.5 * (sig2[0] ** 2 + sig2[1] ** 2)))
            swept = float(dps.sum())  # net whirl angle of the window
            omega_mean = float(omega.mean())
            dphi2 = float(np.dot(dphi, dphi)) / n
            # Finite sums of R and V_rel are enough to catch inf/NaN from overflow (a
            # finite sum can only turn infinite if the values are absurdly large anyway).
            if not (finite and math.isfinite(omega_mean) and math.isfinite(dphi2)
                    and math.isfinite(sigma) and math.isfinite(swept)):
                raise ValueError('kinematics: values too large or degenerate (non-finite '
                                 'intermediate results); check the units (metres) of the '
                                 'probe signals')
            vrel_sigma = sigma * math.sqrt(self.sg.derivative_gain ** 2 + 2.0 * dphi2)
            thr = max(self.k_sigma * vrel_sigma, self.rel_floor * abs(omega_mean) * self.rd)
            # ψ = θ − φ only matters modulo 2π (for the bins); its turns come from the sums
            # of the wrapped steps.
            turns = abs(float(dth.sum()) - swept) / TWO_PI
            folded = None
            if n_contact == n and turns >= self.min_turns and vrel_sigma > 0:
                folded = fold_sticking(vrel, psi, vrel_sigma, self.fold_bins, self.k_sigma,
                                       turns=turns)
                if folded is not None and folded.residual_ratio > self.max_fold_residual:
                    folded = None
            if folded is not None:
                method = 'folded'
                stick = _stick_mask(folded.cover, folded.bin_index)  # cover[b] >= 0.5
                stick_fraction = folded.tau_rel
                crossings = int(round(folded.crossings_per_turn * turns))
            else:
                method = 'threshold'
                stick = clean_runs(contact & (np.abs(vrel) < thr), self.min_stick,
                                   self.min_slip) & contact
                stick_fraction = float(np.count_nonzero(stick)) / n
                crossings = count_crossings(vrel, thr, stick, contact)
            duration = (n - 1) * self.h
        whirl_speed = swept / duration if duration > 0 else math.nan
        if abs(swept) < math.pi:
            direction = 'none'
        else:
            direction = 'forward' if swept > 0 else 'backward'
        return Kinematics(
            tau=self._tau(n), r=r, dphi=dphi, vrel=vrel, omega=omega,
            contact=contact, stick=stick, contact_fraction=n_contact / n,
            stick_fraction=stick_fraction, crossings=crossings,
            mean_vrel=(float(vrel.mean()) if n_contact == n else
                       float(vrel[contact].mean()) if n_contact else math.nan),
            omega_mean=omega_mean, whirl_speed=whirl_speed,
            whirl_hz=whirl_speed * self.scale.natural_frequency_hz, whirl_direction=direction,
            noise_sigma=sigma, vrel_sigma=vrel_sigma, stick_threshold=thr,
            stick_method=method, psi_turns=turns, folded=folded)
