"""The sim's probe model (rotor_monitor.sim.probes): projections, noise, runout, phase."""

import math

import numpy as np
import pytest

from rotor_monitor.sim.params import SimConfig
from rotor_monitor.sim.probes import keyphasor_phase, ProbeModel


def _circle(n=400, r=3.0, w=-1.7, phi0=0.4, om=0.6, dt=0.01):
    tau = np.arange(n) * dt
    phi = phi0 + w * tau
    return tau, r * np.cos(phi), r * np.sin(phi), np.mod(om * tau + 0.2, 2 * np.pi)


@pytest.mark.parametrize('ax, ay', [(45.0, 135.0), (0.0, 90.0), (30.0, -60.0)])
def test_probe_readings_are_projections_on_the_probe_axes(ax, ay):
    """Readings are e (X cos a + Y sin a); the complex reading turns with the whirl."""
    e = 2e-4
    cfg = SimConfig(probe_x_angle_deg=ax, probe_y_angle_deg=ay, noise_m_rms=0.0)
    tau, x, y, th = _circle()
    dx, dy = ProbeModel(cfg).measure(x, y, th)
    a, b = math.radians(ax), math.radians(ay)
    np.testing.assert_allclose(dx, e * (x * math.cos(a) + y * math.sin(a)), atol=1e-18)
    np.testing.assert_allclose(dy, e * (x * math.cos(b) + y * math.sin(b)), atol=1e-18)
    # Orthogonal probes: |reading| = e R; for Y 90° counterclockwise of X, the complex
    # reading x + i y turns with the whirl (backward here), for the mirrored pair against.
    z = dx + 1j * dy
    np.testing.assert_allclose(np.abs(z), e * 3.0, rtol=1e-12)
    rate = np.polyfit(tau, np.unwrap(np.angle(z)), 1)[0]
    handed = 1.0 if (ay - ax) % 360.0 == 90.0 else -1.0
    assert rate == pytest.approx(handed * -1.7, rel=1e-9)


def test_scale_errors_scale_each_probe_reading():
    """A probe with scale error g reads (1 + g) times its nominal projection."""
    tau, x, y, th = _circle()
    nominal = ProbeModel(SimConfig(noise_m_rms=0.0)).measure(x, y, th)
    off = ProbeModel(SimConfig(noise_m_rms=0.0, probe_x_scale_error=0.015,
                               probe_y_scale_error=-0.02)).measure(x, y, th)
    np.testing.assert_allclose(off[0], 1.015 * nominal[0], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(off[1], 0.98 * nominal[1], rtol=1e-12, atol=1e-18)


def test_noise_is_the_documented_seeded_sequence_and_runout_is_1x():
    """Noise = σ · default_rng(seed).standard_normal((n, 2)), drawn block after block."""
    cfg = SimConfig(noise_m_rms=3e-6, noise_seed=11, runout_m=5e-6, runout_angle_deg=30.0)
    tau, x, y, th = _circle(n=300)
    model = ProbeModel(cfg)
    blocks = [model.measure(x[i:i + 100], y[i:i + 100], th[i:i + 100])
              for i in (0, 100, 200)]
    dx = np.concatenate([b[0] for b in blocks])
    dy = np.concatenate([b[1] for b in blocks])
    clean = ProbeModel(cfg.replace(noise_m_rms=0.0, runout_m=0.0)).measure(x, y, th)
    noise = np.random.default_rng(11).standard_normal((300, 2)) * 3e-6
    a = np.radians([45.0, 135.0])
    run = [5e-6 * np.cos(th + math.radians(30.0) - ai) for ai in a]
    np.testing.assert_allclose(dx, clean[0] + run[0] + noise[:, 0], rtol=0, atol=1e-19)
    np.testing.assert_allclose(dy, clean[1] + run[1] + noise[:, 1], rtol=0, atol=1e-19)
    # The same seed gives the same stream; another seed another one.
    again = ProbeModel(cfg).measure(x[:100], y[:100], th[:100])
    assert np.array_equal(again[0], blocks[0][0])
    other = ProbeModel(cfg.replace(noise_seed=12)).measure(x[:100], y[:100], th[:100])
    assert not np.array_equal(other[0], blocks[0][0])


def test_keyphasor_phase_rewraps_round_off():
    """Angles a few ulps outside [0, 2π) come back inside; others are unchanged."""
    th = np.array([0.0, 1.0, -5.7e-14, 2 * np.pi, 2 * np.pi + 0.5, 6.283185307179585])
    out = keyphasor_phase(th)
    assert ((out >= 0) & (out < 2 * np.pi)).all()
    assert out[1] == 1.0 and out[5] == th[5]
    assert out[4] == pytest.approx(0.5)
