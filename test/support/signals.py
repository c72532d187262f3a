# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Known-answer probe streams for the detector tests, packed by hand from the wire format.

Imported by the detector tests; test_support_signals checks the generators.

The messages are built from the interface description (README /
rotor_monitor.interface.probe_stream docstring), not with the codec under test:
point_step 32, four little-endian FLOAT64 fields t_offset, x, y, phase at offsets 0, 8,
16, 24.
"""

import math
from typing import Callable, List, Optional, Sequence

import numpy as np

from rotor_monitor.core.analytic import rolling_radius
from rotor_monitor.interface.messages import PointCloud2, PointField

FS = 10000.0          # Hz
FN = 100.0            # Hz, natural frequency
E = 0.2e-3            # m, eccentricity
OMEGA2 = 2.0 * math.pi * FN
R0, RD = 1.05, 21.0   # the paper's base set


def pack(stamp_ns: int, t_offset: Sequence[float], x: Sequence[float], y: Sequence[float],
         phase: Sequence[float], frame_id: str = 'rotor_probe_plane') -> PointCloud2:
    """Build a probe-stream PointCloud2 from arrays, following the wire format."""
    n = len(t_offset)
    data = np.empty((n, 4), dtype='<f8')
    data[:, 0], data[:, 1], data[:, 2], data[:, 3] = t_offset, x, y, phase
    msg = PointCloud2()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, n
    msg.fields = [PointField(name=name, offset=8 * i, datatype=PointField.FLOAT64, count=1)
                  for i, name in enumerate(('t_offset', 'x', 'y', 'phase'))]
    msg.is_bigendian = False
    msg.point_step = 32
    msg.row_step = 32 * n
    msg.data = data.tobytes()
    msg.is_dense = True
    return msg


def probe_readings(x: np.ndarray, y: np.ndarray, angles_deg=(45.0, 135.0)):
    """Return the readings d = X cos a + Y sin a of the two probes."""
    ax, ay = (math.radians(a) for a in angles_deg)
    return x * math.cos(ax) + y * math.sin(ax), x * math.cos(ay) + y * math.sin(ay)


def stream(orbit: Callable[[np.ndarray], np.ndarray], omega: float, seconds: float,
           block: int = 1024, fs: float = FS, angles_deg=(45.0, 135.0),
           noise_m: float = 0.0, t0_ns: int = 0, seed: int = 1,
           start_sample: int = 0) -> List[PointCloud2]:
    """
    Probe blocks of a shaft orbit given as a function of time.

    Parameters
    ----------
    orbit : callable
        t [s] → complex shaft position z = X + iY [m] in the frame.
    omega : float
        Nondimensional rotor speed Ω: keyphasor phase θ = Ω ω2 t mod 2π.
    seconds : float
        Duration (whole blocks).
    block, fs, angles_deg, noise_m, t0_ns, seed, start_sample
        Block size, sample rate, probe angles, probe noise rms, stamp of sample 0, noise
        seed, index of the first sample.

    """
    rng = np.random.default_rng(seed)
    msgs = []
    n_blocks = int(round(seconds * fs / block))
    for k in range(n_blocks):
        i0 = start_sample + k * block
        t = (i0 + np.arange(block)) / fs
        z = orbit(t)
        px, py = probe_readings(z.real, z.imag, angles_deg)
        if noise_m:
            px = px + rng.normal(0.0, noise_m, block)
            py = py + rng.normal(0.0, noise_m, block)
        phase = np.mod(omega * OMEGA2 * t, 2.0 * math.pi)
        stamp = t0_ns + int(round(i0 * 1e9 / fs))
        msgs.append(pack(stamp, np.arange(block) / fs, px, py, phase))
    return msgs


def rolling_orbit(omega: float, r: Optional[float] = None):
    """
    Exact steady pure rolling (dry whip): radius R, whirl φ' = −Ω Rd / R, so V_rel = 0.

    Returns
    -------
    (orbit, whirl_hz, radius)
        The orbit function, the whirl frequency φ'·f_n [Hz] (negative) and R.

    """
    radius = float(rolling_radius(omega, 0.04, R0, RD)) if r is None else r
    dphi = -omega * RD / radius

    def orbit(t: np.ndarray) -> np.ndarray:
        return E * radius * np.exp(1j * (0.3 + dphi * OMEGA2 * t))

    return orbit, dphi * FN, radius


def synchronous_orbit(omega: float, radius: float, backward: float = 0.0):
    """Forward 1X circle of radius R (plus an optional backward 1X circle), nondimensional."""
    w = omega * OMEGA2

    def orbit(t: np.ndarray) -> np.ndarray:
        return E * (radius * np.exp(1j * (w * t + 0.5)) + backward * np.exp(-1j * w * t))

    return orbit
