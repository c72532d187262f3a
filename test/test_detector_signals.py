# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Known-answer probe streams for the detector tests, packed by hand from the wire format.

Imported by the other test_detector_* modules; its own tests check the generators.

The messages are built from the interface description (README / rotor_monitor.stream
docstring), not with the codec under test: point_step 32, four little-endian FLOAT64
fields t_offset, x, y, phase at offsets 0, 8, 16, 24.
"""

import math
from typing import Callable, List, Optional, Sequence

import numpy as np
import pytest

from rotor_monitor.core.analytic import rolling_radius
from rotor_monitor.stream import PointCloud2, PointField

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


# ---------------------------------------------------------------- checks of the generators

def test_packed_blocks_decode_to_the_same_samples():
    """The hand-packed wire format is the one the stream codec reads."""
    from rotor_monitor.stream import decode_block

    orbit, _, _ = rolling_orbit(0.4)
    msg = stream(orbit, 0.4, 0.2048, block=2048, t0_ns=5_000_000_000)[0]
    blk = decode_block(msg)
    t = np.arange(2048) / FS
    z = orbit(t)
    px, py = probe_readings(z.real, z.imag)
    assert blk.stamp_ns == 5_000_000_000
    np.testing.assert_array_equal(blk.x, px)
    np.testing.assert_array_equal(blk.y, py)
    np.testing.assert_allclose(blk.t_offset, t, rtol=0, atol=1e-15)


def test_rolling_orbit_has_zero_slip_speed():
    """V_rel = Ω Rd + φ' R vanishes on the generated dry-whip orbit (analytic derivative)."""
    omega = 0.8
    orbit, whirl_hz, radius = rolling_orbit(omega)
    t = np.linspace(0.0, 0.1, 1001)
    z = orbit(t) / E
    dz = np.gradient(z, t * OMEGA2)  # d/dτ
    dphi = np.imag(dz / z)
    vrel = omega * RD + dphi * np.abs(z)
    assert np.max(np.abs(vrel[5:-5])) < 1e-3 * omega * RD
    assert whirl_hz == pytest.approx(-omega * RD / radius * FN)
    assert radius > R0


def test_probe_readings_invert_for_both_mountings():
    """Readings of probes at 0°/90° are X, Y; at 45°/135° they mix both, invertibly."""
    x, y = np.array([1.0, 0.0, 2.0]), np.array([0.0, 1.0, -1.0])
    dx, dy = probe_readings(x, y, (0.0, 90.0))
    np.testing.assert_allclose(dx, x, atol=1e-15)
    np.testing.assert_allclose(dy, y, atol=1e-15)
    dx, dy = probe_readings(x, y)
    s = math.sqrt(0.5)
    np.testing.assert_allclose(dx, s * (x + y))
    np.testing.assert_allclose(dy, s * (y - x))
