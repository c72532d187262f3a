"""The sim's configuration (rotor_monitor.sim.params): defaults, values, combinations."""

import math

import pytest

from rotor_monitor.sim.params import (ConfigError, PARAM_BY_NAME, PARAMS, RUNTIME_PARAMS,
                                      SimConfig)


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
    ('probe_y_angle_deg', 225.0, 'parallel'),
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
