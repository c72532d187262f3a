"""Tests of the sim node's ROS-free parts: configuration, speed profile, probe model, truth."""

import math

import numpy as np
import pytest

from rotor_monitor.core.analytic import critical_speed, rolling_radius, rolling_whirl_speed
from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.simulate import Events, Simulator, Trajectory
from rotor_monitor.sim_config import (ConfigError, PARAM_BY_NAME, PARAMS, RUNTIME_PARAMS,
                                      SimConfig, SpeedProfile)
from rotor_monitor.sim_signals import (block_stats, ground_truth, keyphasor_phase,
                                       ProbeModel, TRUTH_KEYS)


def test_defaults_are_the_paper_base_set_on_the_documented_scale():
    """f_n 100 Hz, e 0.2 mm: R0 = 1.05, Rd = 21, 2400 rpm is Ω = 0.4."""
    cfg = SimConfig()
    p = cfg.rotor_params(cfg.speed_rpm)
    assert (p.beta, p.zeta, p.gamma, p.mu) == (0.04, 0.05, 0.05, 0.2)
    assert p.r0 == pytest.approx(1.05, rel=1e-12) and p.rd == pytest.approx(21.0, rel=1e-12)
    assert p.omega == pytest.approx(0.4, rel=1e-12)
    assert cfg.dt_tau == pytest.approx(2 * math.pi * 100.0 / 10_000.0, rel=1e-15)
    assert cfg.block_period_s == pytest.approx(cfg.block_size / 10_000.0)
    # Every dataclass field has exactly one spec with the same default.
    assert set(cfg.as_dict()) == set(PARAM_BY_NAME)
    for spec in PARAMS:
        assert cfg.as_dict()[spec.name] == spec.default, spec.name
        assert type(cfg.as_dict()[spec.name]) is type(spec.default)
    assert set(RUNTIME_PARAMS) == {'gamma', 'mu', 'profile', 'speed_rpm', 'ramp_start_rpm',
                                   'ramp_end_rpm', 'ramp_rate_rpm_per_s'}


@pytest.mark.parametrize('name, value, needle', [
    ('natural_frequency_hz', 0.0, 'natural_frequency_hz'),
    ('eccentricity_m', -1e-4, 'eccentricity_m'),
    ('mu', -0.1, 'mu'),
    ('mu', math.nan, 'finite'),
    ('beta', 'x', 'number'),
    ('block_size', 0, 'block_size'),
    ('block_size', 10 ** 6, 'block_size'),
    ('block_size', 12.0, 'integer'),
    ('noise_seed', -1, 'noise_seed'),
    ('profile', 'zigzag', 'constant, ramp'),
    ('initial_whirl', 'sideways', 'backward, forward'),
    ('reliable', 1, 'true or false'),
    ('rate_factor', -1.0, 'rate_factor'),
    ('machine_name', '  ', 'empty'),
    ('ramp_rate_rpm_per_s', 0.0, '> 0'),
    ('clearance_m', 5e-3, 'smaller than disk_radius_m'),
    ('probe_y_angle_deg', 100.0, 'orthogonal'),
    ('sample_rate_hz', 300.0, 'samples per'),
    ('speed_rpm', 200_000.0, 'sample_rate_hz'),
    ('unknown_thing', 1.0, 'unknown'),
])
def test_each_invalid_value_names_the_parameter(name, value, needle):
    """Single values and combinations are refused with a message naming the cause."""
    with pytest.raises(ConfigError) as err:
        SimConfig().replace(**{name: value})
    text = str(err.value)
    assert needle in text, text
    assert text.split(':')[0] in PARAM_BY_NAME or text.startswith('unknown_thing')


@pytest.mark.parametrize('spec', PARAMS, ids=[p.name for p in PARAMS])
def test_every_parameter_refuses_a_wrong_type_and_out_of_range_values(spec):
    """Each parameter: a value of the wrong type, and values below/above its range."""
    wrong = {bool: 'yes', int: 'many', float: 'fast', str: 3}[type(spec.default)]
    bad = [wrong]
    if spec.lo is not None:
        step = 1 if isinstance(spec.default, int) else abs(spec.lo) * 0.5 + 1e-3
        bad += [spec.lo - step, spec.hi * 2 + 1]
    if spec.choices:
        bad.append('none_of_them')
    for value in bad:
        if isinstance(spec.default, int) and not isinstance(spec.default, bool) and \
                isinstance(value, float):
            value = int(value) if value == int(value) else value
        with pytest.raises(ConfigError) as err:
            SimConfig().replace(**{spec.name: value})
        assert str(err.value).startswith(spec.name + ': '), (value, str(err.value))


def test_valid_variants_are_accepted():
    """Ints for floats, a left-handed orthogonal pair, a ramp and a coast-down."""
    cfg = SimConfig(speed_rpm=3000, probe_x_angle_deg=0.0, probe_y_angle_deg=-90.0)
    assert cfg.speed_rpm == 3000.0 and isinstance(cfg.speed_rpm, float)
    assert SimConfig(probe_x_angle_deg=350.0, probe_y_angle_deg=80.0).probe_y_angle_deg == 80
    cfg = SimConfig(profile='ramp', ramp_start_rpm=3000.0, ramp_end_rpm=600.0)
    assert cfg.max_speed_rpm == 3000.0
    # Nyquist-type limit follows the profile: a ramp to a high speed needs a higher rate.
    with pytest.raises(ConfigError, match='sample_rate_hz'):
        SimConfig(profile='ramp', ramp_end_rpm=200_000.0)
    assert SimConfig(profile='ramp', ramp_end_rpm=200_000.0, sample_rate_hz=20_000.0)


def test_ramp_profile_is_linear_and_holds_the_end_speed():
    """Run-up and coast-down at the given rate from the profile start, then hold."""
    up = SpeedProfile(SimConfig(profile='ramp', ramp_start_rpm=600.0, ramp_end_rpm=1200.0,
                                ramp_rate_rpm_per_s=300.0), t0_s=10.0)
    assert up.rpm_at(0.0) == 600.0 and up.rpm_at(10.0) == 600.0
    assert up.rpm_at(11.0) == pytest.approx(900.0)
    assert up.rpm_at(12.0) == pytest.approx(1200.0) and up.rpm_at(99.0) == 1200.0
    assert up.ramp_end_s() == pytest.approx(12.0)
    down = SpeedProfile(SimConfig(profile='ramp', ramp_start_rpm=3000.0, ramp_end_rpm=0.0,
                                  ramp_rate_rpm_per_s=1000.0))
    assert down.rpm_at(1.5) == pytest.approx(1500.0) and down.rpm_at(5.0) == 0.0
    const = SpeedProfile(SimConfig(speed_rpm=1234.0, profile='constant'))
    assert const.rpm_at(0.0) == const.rpm_at(1e6) == 1234.0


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


def _traj(modes, vrel, ev_tau=(), ev_kind=(), ev_mode=(), dt=1.0):
    n = len(modes)
    z = np.zeros(n)
    ev = Events(np.asarray(ev_tau, dtype=float), np.asarray(ev_kind, dtype=np.int8),
                np.asarray(ev_mode, dtype=np.int8), np.zeros(len(ev_tau)),
                np.zeros(len(ev_tau)))
    return Trajectory(tau=np.arange(n) * dt, x=z, y=z, r=z + 2.0, dr=z, phi=z, dphi=z - 0.5,
                      theta=z, vrel=np.asarray(vrel, dtype=float),
                      mode=np.asarray(modes, dtype=np.int8), events=ev)


def test_block_stats_sum_the_time_between_events():
    """Durations by hand: stick 0–2.5, slip 2.5–7, stick 7–10 of a 10-long block."""
    S, P = int(Mode.STICK), int(Mode.SLIP_POS)
    modes = [S, S, S, P, P, P, P, S, S, S]
    tr = _traj(modes, [0, 0, 0, .1, .2, .3, .2, 0, 0, 0], ev_tau=[2.5, 7.0],
               ev_kind=[EventKind.SLIP, EventKind.STICK], ev_mode=[P, S])
    st = block_stats(tr, 10.0)
    assert st.duration == 10.0
    assert st.contact_fraction == 1.0
    assert st.stick_fraction == pytest.approx(0.55, abs=1e-15)
    assert (st.crossings, st.sticks, st.slips) == (0, 1, 1)
    assert st.mean_vrel == pytest.approx(0.08)
    assert st.regime == Regime.STICK_SLIP
    # Events outside (τ0, τ_end] and out of order are handled.
    tr2 = _traj(modes, np.zeros(10), ev_tau=[7.0, 2.5, 11.0],
                ev_kind=[EventKind.STICK, EventKind.SLIP, EventKind.SLIP],
                ev_mode=[S, P, P])
    assert block_stats(tr2, 10.0).stick_fraction == pytest.approx(0.55, abs=1e-15)


def test_block_stats_regimes_without_events_are_exact():
    """A block in one mode has fractions exactly 0 or 1 and the matching regime."""
    n = 8
    stick = block_stats(_traj([int(Mode.STICK)] * n, np.zeros(n)), 8.0)
    assert (stick.contact_fraction, stick.stick_fraction) == (1.0, 1.0)
    assert stick.regime == Regime.PURE_ROLLING
    free = block_stats(_traj([int(Mode.FREE)] * n, np.zeros(n)), 8.0)
    assert (free.contact_fraction, free.regime) == (0.0, Regime.NO_CONTACT)
    assert math.isnan(free.mean_vrel)
    fwd = block_stats(_traj([int(Mode.SLIP_POS)] * n, np.ones(n)), 8.0)
    assert fwd.regime == Regime.FORWARD_RUB
    back = block_stats(_traj([int(Mode.SLIP_NEG)] * n, -np.ones(n)), 8.0)
    assert back.regime == Regime.BACKWARD_SLIP
    F, P = int(Mode.FREE), int(Mode.SLIP_POS)
    rub = block_stats(_traj([F, F, P, P, F, F, F, F], np.ones(8), ev_tau=[1.5, 3.5],
                            ev_kind=[EventKind.CONTACT, EventKind.SEPARATION],
                            ev_mode=[P, F]), 8.0)
    assert rub.contact_fraction == pytest.approx(0.25) and rub.contacts == 1
    assert rub.regime == Regime.INTERMITTENT_RUB


def test_ground_truth_of_pure_rolling_matches_the_analytic_solution():
    """Without unbalance at Ω = 0.4, μ = 0.2 the backward start rolls at the analytic R."""
    cfg = SimConfig(unbalance=False)
    sim = Simulator(cfg.rotor_params(2400.0))
    traj = sim.advance(512, cfg.dt_tau)
    regime, values = ground_truth(cfg, traj, sim.tau, 2400.0, sim.tau_rel_last_period,
                                  123, 4)
    truth = dict(zip(TRUTH_KEYS, values))
    assert len(values) == len(TRUTH_KEYS) == len(set(TRUTH_KEYS))
    assert regime == Regime.PURE_ROLLING and truth['regime'] == 'pure_rolling'
    assert (truth['contact'], truth['sticking'], truth['mode']) == ('true', 'true', 'stick')
    r_roll = float(rolling_radius(0.4, 0.04, 1.05, 21.0))
    assert float(truth['radius']) == pytest.approx(r_roll, rel=1e-9)
    assert float(truth['radius_m']) == pytest.approx(r_roll * 2e-4, rel=1e-9)
    w = float(rolling_whirl_speed(0.4, 0.04, 1.05, 21.0))
    assert float(truth['whirl_speed']) == pytest.approx(w, rel=1e-9)
    assert float(truth['whirl_hz']) == pytest.approx(w * 100.0, rel=1e-9) and w < 0
    assert abs(float(truth['vrel'])) < 1e-12 and float(truth['tau_rel']) == 1.0
    assert float(truth['omega']) == pytest.approx(0.4)
    oc = float(critical_speed(0.2, 0.04, 0.05, 0.05, 1.05, 21.0))
    assert float(truth['omega_c']) == pytest.approx(oc, rel=1e-12)
    assert float(truth['omega_c_rpm']) == pytest.approx(oc * 6000.0, rel=1e-12)
    assert truth['stamp_ns'] == '123' and truth['sequence'] == '4'
    assert truth['last_sample_ns'] == str(123 + 511 * 100_000)
    # Below μ_lim there is no critical speed: 'nan', not an error.
    _, values = ground_truth(cfg.replace(mu=0.1), traj, sim.tau, 2400.0, None, 0, 0)
    truth = dict(zip(TRUTH_KEYS, values))
    assert truth['omega_c'] == 'nan' and truth['tau_rel'] == 'nan'
