"""
What the simulated probes measure, and the model's ground truth of one block (ROS-free).

Probe model (all lengths in metres, angles counterclockwise from +x of the stator-fixed
``rotor_probe_plane``):

    d_i = (e cos a_i) X + (e sin a_i) Y + ρ cos(θ + (ψ − a_i)) + σ n_i

evaluated left to right, where (X, Y) = (R cos φ, R sin φ) is the nondimensional disk
centre, e the eccentricity, a_i the mounting angle of probe i, θ the rotor angle from the
keyphasor mark, ρ and ψ the amplitude and rotor angle of a once-per-revolution runout of
the probe track, and n_i white standard normal noise of rms σ.  The noise of a block of n
samples is ``rng.standard_normal((n, 2))`` (column 0 for the X probe, 1 for Y: the draws
alternate X, Y sample by sample) from one ``numpy.random.default_rng(noise_seed)`` that
lives as long as the simulation, so an offline run with the same seed and the same block
sizes reproduces it exactly (the draws are made ahead in chunks, inside numba, which
gives numpy's exact sequence whatever the grouping).

The per-sample work (probe model, phase wrap, packing into the 32-byte stream rows) and
the block statistics are small numba kernels: the node must add at most 30 % to the cost
of the integrator, and numpy's per-call overhead on 1024-sample arrays would not allow it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math
from typing import Any, List, Optional, Tuple

import numba as nb
import numpy as np

from rotor_monitor.core.analytic import critical_speed
from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.regimes import Regime, regime_from_stats
from rotor_monitor.sim_config import SimConfig

TWO_PI = 2.0 * math.pi
_jit = nb.njit(cache=True, nogil=True)


@_jit
def _wrap(th):
    if th < 0.0 or th >= TWO_PI:
        th = th - TWO_PI * math.floor(th / TWO_PI)
        if th < 0.0 or th >= TWO_PI:
            th = 0.0
    return th


@_jit
def _normals_kernel(rng, out):
    """Fill ``out`` with standard normals from a numpy Generator (numpy's exact order)."""
    flat = out.reshape(-1)
    for i in range(flat.shape[0]):
        flat[i] = rng.standard_normal()


@_jit
def _pack_kernel(x, y, theta, noise, sigma, coef, runout, shift, t_offset, rows):
    """Fill rows (n × 4) with t_offset, readings, wrapped phase; return the bad values."""
    n = x.shape[0]
    bad = 0
    for k in range(n):
        th = theta[k]
        rows[k, 0] = t_offset[k]
        for i in range(2):
            d = coef[i, 0] * x[k] + coef[i, 1] * y[k]
            if runout != 0.0:
                d += runout * math.cos(th + shift[i])
            if sigma != 0.0:
                d += sigma * noise[k, i]
            rows[k, 1 + i] = d
            if not math.isfinite(d):
                bad += 1
        if not math.isfinite(th):
            bad += 1
            th = 0.0
        rows[k, 3] = _wrap(th)
    return bad


@_jit
def _wrap_kernel(theta, out):
    for k in range(theta.shape[0]):
        out[k] = _wrap(theta[k])


def keyphasor_phase(theta: np.ndarray) -> np.ndarray:
    """
    Return the rotor angle wrapped to [0, 2π), as the probe stream requires.

    The integrator wraps θ itself, but θ − 2π floor(θ / 2π) can come out a few ulps below
    0 (e.g. −6e-14) when θ is just under a multiple of 2π; such samples are re-wrapped.

    """
    theta = np.ascontiguousarray(theta, dtype=np.float64)
    out = np.empty_like(theta)
    _wrap_kernel(theta, out)
    return out


class ProbeModel:
    """
    A pair of proximity probes with noise and runout.

    Parameters
    ----------
    cfg : SimConfig
        Mounting angles, eccentricity, noise (rms, seed) and runout.

    """

    #: Noise pairs drawn at a time.
    NOISE_CHUNK = 16384

    def __init__(self, cfg: SimConfig) -> None:
        """Set up the geometry and the noise generator."""
        self.e = cfg.eccentricity_m
        self.angles = np.radians([cfg.probe_x_angle_deg, cfg.probe_y_angle_deg])
        # Row i: (e cos a_i, e sin a_i), the projection of (X, Y) on probe i in metres.
        self.coef = np.stack([self.e * np.cos(self.angles), self.e * np.sin(self.angles)],
                             axis=1)
        self.noise = cfg.noise_m_rms
        self.runout = cfg.runout_m
        self.runout_angle = math.radians(cfg.runout_angle_deg)
        self.shift = self.runout_angle - self.angles
        self.rng = np.random.default_rng(cfg.noise_seed)
        # Normals are drawn ahead in chunks: handing the Generator to numba costs ~7 µs a
        # call, and the sequence does not depend on how the draws are grouped.
        self._normals = np.zeros((0, 2))
        self._used = 0

    def _noise(self, n: int) -> np.ndarray:
        """Return the next n (X, Y) pairs of standard normals."""
        if self._used + n > self._normals.shape[0]:
            rest = self._normals[self._used:]
            fresh = np.empty((max(n, self.NOISE_CHUNK), 2))
            _normals_kernel(self.rng, fresh)
            self._normals = np.concatenate([rest, fresh]) if rest.shape[0] else fresh
            self._used = 0
        out = self._normals[self._used:self._used + n]
        self._used += n
        return out

    def pack(self, x: np.ndarray, y: np.ndarray, theta: np.ndarray, t_offset: np.ndarray,
             rows: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return one block as stream rows: t_offset, X reading, Y reading, phase.

        Parameters
        ----------
        x, y : numpy.ndarray
            Nondimensional disk centre X = R cos φ, Y = R sin φ.
        theta : numpy.ndarray
            Rotor angle [rad] (wrapped to [0, 2π) on output).
        t_offset : numpy.ndarray
            Sample times after the block stamp [s].
        rows : numpy.ndarray, optional
            Output array (n × 4 float64) to reuse.

        Returns
        -------
        numpy.ndarray
            (n × 4) rows, the layout of :data:`rotor_monitor.stream.SAMPLE_DTYPE`; each
            call draws the next noise block.  The phases are in [0, 2π).

        Raises
        ------
        ValueError
            If a reading or a phase is not finite.

        """
        n = len(x)
        if rows is None or rows.shape != (n, 4):
            rows = np.empty((n, 4))
        noise = self._noise(n) if self.noise else self._normals[:0]
        bad = _pack_kernel(np.ascontiguousarray(x, dtype=np.float64),
                           np.ascontiguousarray(y, dtype=np.float64),
                           np.ascontiguousarray(theta, dtype=np.float64), noise,
                           float(self.noise), self.coef, float(self.runout), self.shift,
                           np.ascontiguousarray(t_offset, dtype=np.float64), rows)
        if bad:
            raise ValueError(f'{bad} non-finite probe reading(s) or phase(s) in the block')
        return rows

    def measure(self, x: np.ndarray, y: np.ndarray, theta: np.ndarray
                ) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the X and Y probe readings [m] of one block.

        Parameters
        ----------
        x, y : numpy.ndarray
            Nondimensional disk centre X = R cos φ, Y = R sin φ.
        theta : numpy.ndarray
            Rotor angle [rad].

        Returns
        -------
        tuple of numpy.ndarray
            Readings of the X and the Y probe; each call draws the next noise block.

        """
        rows = self.pack(x, y, theta, np.zeros(len(x)))
        return rows[:, 1].copy(), rows[:, 2].copy()


@dataclass(frozen=True)
class BlockStats:
    """
    Exact statistics of one block, from the located events of the integrator.

    Attributes
    ----------
    duration : float
        Nondimensional length of the block interval [τ0, τ0 + n dt).
    contact_fraction : float
        Fraction of it in contact (R ≥ R0).
    stick_fraction : float
        Fraction of it on Σs (pure rolling / sticking).
    crossings, contacts, separations, sticks, slips : int
        Events of each kind inside the interval.
    mean_vrel : float
        Mean V_rel over the contact samples (NaN without contact).
    regime : Regime
        regime_from_stats(contact_fraction, stick_fraction, crossings, mean_vrel).

    """

    duration: float
    contact_fraction: float
    stick_fraction: float
    crossings: int
    contacts: int
    separations: int
    sticks: int
    slips: int
    mean_vrel: float
    regime: Regime


# Layout of the kernel's output vector.
_O_DUR = 0        # 4 durations by Mode
_O_COUNT = 4      # 5 event counts by EventKind
_O_PRESENT = 9    # 4 flags: the mode occurs in the block
_O_MEAN = 13      # mean V_rel over the contact samples
_O_NCONTACT = 14  # number of contact samples (−1: events out of time order)
_O_SIZE = 15


@_jit
def _stats_kernel(t0, tau_end, ev_tau, ev_kind, ev_mode, mode, vrel, out):
    """Mode durations, event counts and mean V_rel of a block, into ``out``."""
    cur = mode[0]
    last = t0
    out[_O_PRESENT + cur] = 1.0
    for j in range(ev_tau.shape[0]):
        t = ev_tau[j]
        if t <= t0 or t > tau_end:
            continue
        if t < last:
            out[_O_NCONTACT] = -1.0
            return
        out[_O_DUR + cur] += t - last
        last = t
        out[_O_COUNT + ev_kind[j]] += 1.0
        cur = ev_mode[j]
        out[_O_PRESENT + cur] = 1.0
    out[_O_DUR + cur] += tau_end - last
    n_contact = 0
    acc = 0.0
    for k in range(mode.shape[0]):
        if mode[k] != 0:
            n_contact += 1
            acc += vrel[k]
    out[_O_MEAN] = acc / n_contact if n_contact else math.nan
    out[_O_NCONTACT] = n_contact


def block_stats(traj: Any, tau_end: float) -> BlockStats:
    """
    Compute the exact mode durations and event counts of a block.

    Parameters
    ----------
    traj : Trajectory
        The block as returned by ``Simulator.advance`` (samples from ``traj.tau[0]``).
    tau_end : float
        End of the block interval (``sim.tau`` after the advance).

    Returns
    -------
    BlockStats
        Durations are summed between the events inside (τ0, τ_end], whose ``mode`` is the
        mode after them, starting from the mode of the first sample.

    """
    t0 = float(traj.tau[0])
    tau_end = float(tau_end)
    total = tau_end - t0
    ev = traj.events
    ev_tau, ev_kind, ev_mode = ev.tau, ev.kind, ev.mode
    mode, vrel = traj.mode, traj.vrel
    out = np.zeros(_O_SIZE)
    _stats_kernel(t0, tau_end, ev_tau, ev_kind, ev_mode, mode, vrel, out)
    if out[_O_NCONTACT] < 0:  # events out of time order: sort them, then the same kernel
        order = np.argsort(ev_tau, kind='stable')
        out[:] = 0.0
        _stats_kernel(t0, tau_end, ev_tau[order], ev_kind[order], ev_mode[order], mode,
                      vrel, out)
    n_contact = int(out[_O_NCONTACT])
    present = out[_O_PRESENT:_O_PRESENT + 4]
    n_present = int(present.sum())
    free, stick = int(Mode.FREE), int(Mode.STICK)
    # Exact 0 and 1 where a mode is absent or alone, so that round-off of the summed spans
    # cannot turn "always in contact" into 0.9999999999.
    if not present[free]:
        cf = 1.0
    elif n_present == 1:
        cf = 0.0
    else:
        cf = min(max((total - float(out[_O_DUR + free])) / total, 0.0), 1.0) \
            if total > 0 else 0.0
    if not present[stick]:
        sf = 0.0
    elif n_present == 1:
        sf = 1.0
    else:
        sf = min(max(float(out[_O_DUR + stick]) / total, 0.0), 1.0) if total > 0 else 0.0
    counts = [int(c) for c in out[_O_COUNT:_O_COUNT + 5]]
    crossings = counts[EventKind.CROSSING]
    mean_vrel = float(out[_O_MEAN])
    regime = regime_from_stats(cf, sf, crossings, 0.0 if n_contact == 0 else mean_vrel)
    return BlockStats(duration=total, contact_fraction=cf, stick_fraction=sf,
                      crossings=crossings, contacts=counts[EventKind.CONTACT],
                      separations=counts[EventKind.SEPARATION],
                      sticks=counts[EventKind.STICK], slips=counts[EventKind.SLIP],
                      mean_vrel=mean_vrel, regime=regime)


@lru_cache(maxsize=64)
def _critical_speed(mu: float, beta: float, zeta: float, gamma: float, r0: float,
                    rd: float) -> float:
    return float(critical_speed(mu, beta, zeta, gamma, r0, rd))


def _fmt(value: float) -> str:
    return 'nan' if value != value else repr(float(value))


#: Keys of the ground truth, in the order of :func:`ground_truth`'s values.  The first
#: nine are the interface contract; nondimensional keys use the model's names (MODEL.md),
#: physical keys carry a unit suffix.
TRUTH_KEYS = (
    'regime', 'contact', 'sticking', 'vrel', 'radius', 'tau_rel', 'omega', 'omega_c',
    'whirl_speed', 'mode', 'contact_fraction', 'stick_fraction', 'crossings', 'mean_vrel',
    'vrel_m_s', 'radius_m', 'whirl_hz', 'speed_rpm', 'omega_c_rpm', 'mu', 'gamma',
    'stamp_ns', 'last_sample_ns', 'samples', 'sequence')


def ground_truth(cfg: SimConfig, traj: Any, tau_end: float, speed_rpm: float,
                 tau_rel: Optional[float], stamp_ns: int, sequence: int
                 ) -> Tuple[Regime, List[str]]:
    """
    Return the regime and the ground-truth values of one block, in :data:`TRUTH_KEYS` order.

    ``regime`` and the ``*_fraction``/``crossings``/``mean_vrel`` keys are the exact
    statistics of the block interval (:func:`block_stats`); ``tau_rel`` is the exact τ_rel
    of the last completed relative-angle period; ``contact``, ``sticking``, ``mode``,
    ``vrel``, ``radius`` and ``whirl_speed`` (φ') are those of the block's last sample.

    Parameters
    ----------
    cfg : SimConfig
        Configuration (scale, model coefficients).
    traj : Trajectory
        The block.
    tau_end : float
        End of the block interval.
    speed_rpm : float
        Speed at the block's first sample (it ramps linearly within a ramp block).
    tau_rel : float or None
        ``sim.tau_rel_last_period`` (None before the first period: 'nan').
    stamp_ns : int
        Stamp of the block's first sample.
    sequence : int
        Index of the block since the start.

    Returns
    -------
    tuple
        (Regime of the block, list of value strings).

    """
    st = block_stats(traj, tau_end)
    omega2 = 2.0 * math.pi * cfg.natural_frequency_hz
    omega = speed_rpm * (2.0 * math.pi / 60.0) / omega2
    omega_c = _critical_speed(cfg.mu, cfg.beta, cfg.zeta, cfg.gamma, cfg.r0, cfg.rd)
    mode = Mode(int(traj.mode[-1]))
    vrel, radius, dphi = float(traj.vrel[-1]), float(traj.r[-1]), float(traj.dphi[-1])
    n = len(traj.tau)
    last_ns = stamp_ns + int(round((n - 1) * 1e9 / cfg.sample_rate_hz))
    values = [
        st.regime.value,
        'false' if mode == Mode.FREE else 'true',
        'true' if mode == Mode.STICK else 'false',
        _fmt(vrel), _fmt(radius),
        _fmt(math.nan if tau_rel is None else tau_rel),
        _fmt(omega), _fmt(omega_c), _fmt(dphi),
        mode.name.lower(),
        _fmt(st.contact_fraction), _fmt(st.stick_fraction), str(st.crossings),
        _fmt(st.mean_vrel),
        _fmt(vrel * cfg.eccentricity_m * omega2),
        _fmt(radius * cfg.eccentricity_m),
        _fmt(dphi * cfg.natural_frequency_hz),
        _fmt(speed_rpm),
        _fmt(omega_c * omega2 * 60.0 / (2.0 * math.pi)),
        _fmt(cfg.mu), _fmt(cfg.gamma),
        str(stamp_ns), str(last_ns), str(n), str(sequence),
    ]
    return st.regime, values
