"""
What the simulated probes measure (ROS-free).

Probe model (all lengths in metres, angles counterclockwise from +x of the stator-fixed
``rotor_probe_plane``):

    d_i = clip((e cos a_i) X + (e sin a_i) Y + ρ cos(θ + (ψ − a_i)) + σ n_i, ±L/2)

evaluated left to right, where (X, Y) = (R cos φ, R sin φ) is the nondimensional disk
centre, e the eccentricity, a_i the mounting angle of probe i, θ the rotor angle from the
keyphasor mark, ρ and ψ the amplitude and rotor angle of a once-per-revolution runout of
the probe track, and n_i white standard normal noise of rms σ, and L the probe's linear range
(``probe_linear_range_m``).  A reading is the displacement from the probe's set gap,
which is at the middle of its linear range (the usual installation: an 8 mm probe
linear over 0.25-2.3 mm of gap is set near 1.27 mm), so the probe is linear within
±L/2 of the centred shaft; beyond, its output saturates and the reading stays at the
limit, as a driver's output does at the end of its range (the driver then reports the
probe NOT OK, :attr:`ProbeModel.clipped`).  The noise of a block of n
samples is ``rng.standard_normal((n, 2))`` (column 0 for the X probe, 1 for Y: the draws
alternate X, Y sample by sample) from one ``numpy.random.default_rng(noise_seed)`` that
lives as long as the simulation, so an offline run with the same seed and the same block
sizes reproduces it exactly (the draws are made ahead in chunks, inside numba, which
gives numpy's exact sequence whatever the grouping).

The per-sample work (probe model, phase wrap, packing into the 32-byte stream rows) is
a small numba kernel: the node must add little to the cost of the integrator, and
numpy's per-call overhead on 1024-sample arrays would not allow it.
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

import numba as nb
import numpy as np

from rotor_monitor.sim.params import SimConfig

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
def _pack_kernel(x, y, theta, noise, sigma, coef, runout, shift, limit, t_offset, rows,
                 clipped):
    """
    Fill rows (n × 4) with t_offset, readings, wrapped phase; return the bad values.

    Readings beyond ±limit are set to the limit; ``clipped[i]`` counts them per probe.
    """
    n = x.shape[0]
    bad = 0
    clipped[0] = 0
    clipped[1] = 0
    for k in range(n):
        th = theta[k]
        rows[k, 0] = t_offset[k]
        for i in range(2):
            d = coef[i, 0] * x[k] + coef[i, 1] * y[k]
            if runout != 0.0:
                d += runout * math.cos(th + shift[i])
            if sigma != 0.0:
                d += sigma * noise[k, i]
            if not math.isfinite(d):
                bad += 1
            elif d > limit:
                d = limit
                clipped[i] += 1
            elif d < -limit:
                d = -limit
                clipped[i] += 1
            rows[k, 1 + i] = d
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
    A pair of proximity probes with noise, runout and scale-factor errors.

    Parameters
    ----------
    cfg : SimConfig
        Mounting angles, eccentricity, noise (rms, seed), runout and the probes' scale
        errors.

    """

    #: Noise pairs drawn at a time.
    NOISE_CHUNK = 16384

    def __init__(self, cfg: SimConfig) -> None:
        """Set up the geometry and the noise generator."""
        self.e = cfg.eccentricity_m
        self.angles = np.radians([cfg.probe_x_angle_deg, cfg.probe_y_angle_deg])
        # Row i: (e cos a_i, e sin a_i), the projection of (X, Y) on probe i in metres,
        # times the probe's scale factor relative to its nominal one.
        gain = 1.0 + np.array([cfg.probe_x_scale_error, cfg.probe_y_scale_error])
        self.coef = gain[:, None] * np.stack([self.e * np.cos(self.angles),
                                              self.e * np.sin(self.angles)], axis=1)
        self.noise = cfg.noise_m_rms
        self.runout = cfg.runout_m
        self.runout_angle = math.radians(cfg.runout_angle_deg)
        self.shift = self.runout_angle - self.angles
        self.rng = np.random.default_rng(cfg.noise_seed)
        self.limit_m = 0.5 * cfg.probe_linear_range_m  #: largest |reading| [m]
        #: Samples of the last block clipped at ±limit_m, per probe (X, Y).
        self.clipped = np.zeros(2, dtype=np.int64)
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
            (n × 4) rows, the layout of
            :data:`rotor_monitor.interface.probe_stream.SAMPLE_DTYPE`; each call draws the
            next noise block.  The phases are in [0, 2π); readings beyond the linear
            range are at its limit (counted in :attr:`clipped`).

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
                           float(self.limit_m),
                           np.ascontiguousarray(t_offset, dtype=np.float64), rows,
                           self.clipped)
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
