"""Savitzky–Golay smoothing and differentiation with operators computed once."""

from __future__ import annotations

import math

import numpy as np


class SavitzkyGolay:
    """
    Savitzky–Golay smoothing and first derivative with precomputed operators.

    Equivalent to ``scipy.signal.savgol_filter(a, window_length, polyorder, deriv,
    delta, mode='interp')`` but the coefficients, including the polynomial fits of the
    first and last ``window_length // 2`` samples, are computed once.

    Parameters
    ----------
    window_length : int
        Odd number of samples M of each local fit (≥ polyorder + 2).
    polyorder : int
        Polynomial order (≥ 1).
    delta : float
        Sample spacing, in the unit the derivative is wanted per.

    """

    def __init__(self, window_length: int, polyorder: int, delta: float = 1.0) -> None:
        if isinstance(window_length, bool) or not isinstance(window_length, (int, np.integer)) \
                or window_length < 3 or window_length % 2 == 0:
            raise ValueError(f'Savitzky-Golay window_length must be an odd integer >= 3, '
                             f'got {window_length!r}')
        if isinstance(polyorder, bool) or not isinstance(polyorder, (int, np.integer)) or \
                not 1 <= polyorder < window_length - 1:
            raise ValueError(f'Savitzky-Golay polyorder must be an integer in '
                             f'[1, window_length - 2], got {polyorder!r}')
        if not (math.isfinite(delta) and delta > 0):
            raise ValueError(f'Savitzky-Golay delta must be finite and > 0, got {delta!r}')
        self.window_length = int(window_length)
        self.polyorder = int(polyorder)
        self.delta = float(delta)
        m = self.window_length // 2
        self.half = m
        self.coeffs = {}
        self.left = {}
        self.right = {}
        # Imported here: scipy.signal costs ~0.7 s to import and the detector no longer
        # uses Savitzky-Golay operators (kept for the library's users).
        from scipy.signal import savgol_coeffs
        for d in (0, 1):
            self.coeffs[d] = savgol_coeffs(self.window_length, self.polyorder, deriv=d,
                                           delta=self.delta, use='dot')
            # Row i: value/derivative at sample i of the first (last) M samples' fit.
            self.left[d] = np.array([
                savgol_coeffs(self.window_length, self.polyorder, deriv=d, delta=self.delta,
                              pos=i, use='dot') for i in range(m)])
            self.right[d] = np.array([
                savgol_coeffs(self.window_length, self.polyorder, deriv=d, delta=self.delta,
                              pos=self.window_length - m + i, use='dot') for i in range(m)])
        self._gain = {d: float(np.linalg.norm(self.coeffs[d])) for d in (0, 1)}

    def apply(self, a: np.ndarray, deriv: int = 0) -> np.ndarray:
        """
        Filter along the last axis (needs at least ``window_length`` samples).

        Parameters
        ----------
        a : numpy.ndarray
            Samples, shape (..., n) with n ≥ window_length.
        deriv : int
            0 for smoothing, 1 for the first derivative (per ``delta``).

        Returns
        -------
        numpy.ndarray
            Same shape as ``a``.

        """
        if deriv not in (0, 1):
            raise ValueError(f'deriv must be 0 or 1, got {deriv!r}')
        a = np.ascontiguousarray(a, dtype=float)
        n = a.shape[-1]
        if n < self.window_length:
            raise ValueError(f'Savitzky-Golay needs at least {self.window_length} samples, '
                             f'got {n}')
        m, big_m = self.half, self.window_length
        c = self.coeffs[deriv]
        out = np.empty(a.shape)
        # Interior: numpy's compiled 1-D correlation, row by row (cheaper than a general
        # n-d filter for the few short rows used here).
        rows_in = a.reshape(-1, n)
        rows_out = out.reshape(-1, n)
        for i in range(rows_in.shape[0]):
            rows_out[i, m:n - m] = np.correlate(rows_in[i], c, 'valid')
        out[..., :m] = a[..., :big_m] @ self.left[deriv].T
        out[..., n - m:] = a[..., n - big_m:] @ self.right[deriv].T
        return out

    @property
    def derivative_gain(self) -> float:
        """‖c'‖: noise gain of the derivative operator (σ of the output per unit σ in)."""
        return self._gain[1]

    @property
    def smoothing_gain(self) -> float:
        """‖c‖: noise gain of the smoothing operator."""
        return self._gain[0]
