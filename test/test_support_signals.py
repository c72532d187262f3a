# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""The known-answer probe streams of test/support/signals.py check out."""

import math

import numpy as np
import pytest

from rotor_monitor.interface.probe_stream import decode_block
from support.signals import (  # noqa: I100, I201 - the tests' helpers
    E, FN, FS, OMEGA2, probe_readings, R0, RD, rolling_orbit, stream)


def test_packed_blocks_decode_to_the_same_samples():
    """The hand-packed wire format is the one the stream codec reads."""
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
