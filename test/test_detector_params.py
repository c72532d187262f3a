# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Detector parameters (rotor_monitor.detector.params).

Every parameter refuses wrong types and ranges, combinations are checked, and the
parameter files give the table's defaults.
"""

import math
from pathlib import Path

import pytest

from rotor_monitor.detector.params import (ConfigError, DetectorConfig, PARAM_BY_NAME,
                                           PARAMS, RUNTIME_PARAMS)

REPO = Path(__file__).resolve().parents[1]


def _wrong_type(default):
    if isinstance(default, bool):
        return 1
    if isinstance(default, (int, float)):
        return 'three'
    return 3


@pytest.mark.parametrize('name', [p.name for p in PARAMS])
def test_every_parameter_refuses_a_wrong_type(name):
    """A value of the wrong type is refused with a message that starts with the name."""
    with pytest.raises(ConfigError) as err:
        DetectorConfig(**{name: _wrong_type(PARAM_BY_NAME[name].default)})
    assert str(err.value).startswith(f'{name}:')


@pytest.mark.parametrize('name', [p.name for p in PARAMS
                                  if p.lo is not None and not isinstance(p.default, bool)])
def test_every_ranged_parameter_refuses_values_outside_its_range(name):
    """Just below the lower and just above the upper bound: refused, named."""
    spec = PARAM_BY_NAME[name]
    if isinstance(spec.default, int):
        low, high = int(spec.lo) - 1, int(spec.hi) + 1
    else:
        span = spec.hi - spec.lo
        low, high = spec.lo - 1e-3 * span - 1e-12, spec.hi + 1e-3 * span
    for bad in (low, high):
        with pytest.raises(ConfigError, match=f'^{name}:'):
            DetectorConfig(**{name: bad})
    if isinstance(spec.default, float):
        for bad in (math.nan, math.inf):
            with pytest.raises(ConfigError, match=f'^{name}:'):
                DetectorConfig(**{name: bad})


@pytest.mark.parametrize('name', [p.name for p in PARAMS if p.choices])
def test_choice_parameters_refuse_unknown_values(name):
    """String parameters with choices refuse anything else."""
    with pytest.raises(ConfigError, match=f'^{name}: must be one of'):
        DetectorConfig(**{name: 'bogus'})


@pytest.mark.parametrize('changes, name', [
    ({'clearance_m': 5e-3, 'disk_radius_m': 4.2e-3}, 'clearance_m'),
    ({'clearance_m': 4.2e-3}, 'clearance_m'),
    ({'max_block_size': 8192}, 'max_block_size'),
    ({'window_length': 1024, 'max_block_size': 2048}, 'max_block_size'),
    ({'sg_window': 16}, 'sg_window'),
    ({'sg_window': 5, 'sg_order': 4}, 'sg_order'),
    ({'window_length': 16, 'max_block_size': 16, 'sg_window': 21}, 'sg_window'),
    ({'probe_x_angle_deg': 30.0, 'probe_y_angle_deg': 210.0}, 'probe_y_angle_deg'),
    ({'sample_rate_hz': 300.0}, 'sample_rate_hz'),
    ({'natural_frequency_hz': 5000.0}, 'sample_rate_hz'),
    ({'machine_name': '  '}, 'machine_name'),
    ({'rerun_mode': 'save', 'rerun_path': ''}, 'rerun_path'),
    ({'rerun_mode': 'connect', 'rerun_address': ''}, 'rerun_address'),
])
def test_invalid_combinations_are_refused(changes, name):
    """Combinations the analysis cannot work with name the first parameter involved."""
    with pytest.raises(ConfigError, match=f'^{name}:'):
        DetectorConfig(**changes)


def test_valid_non_default_values_are_kept_and_replace_validates():
    """Good values survive; replace() re-validates and leaves the original unchanged."""
    cfg = DetectorConfig(mu=0.3, window_length=8192, max_block_size=8192,
                         probe_x_angle_deg=0.0, probe_y_angle_deg=90.0, rerun_mode='off')
    assert cfg.mu == 0.3 and cfg.window.length == 8192 and cfg.window.hop == 4096
    assert cfg.machine.r0 == pytest.approx(1.05) and cfg.machine.rd == pytest.approx(21.0)
    with pytest.raises(ConfigError, match='^window_length:'):
        cfg.replace(window_length=8)
    with pytest.raises(ConfigError, match='^nonsense:'):
        cfg.replace(nonsense=1)
    assert cfg.window_length == 8192
    assert DetectorConfig(mu=1).mu == 1.0  # an int for a float parameter is accepted


def test_yaml_file_lists_every_parameter_with_its_default():
    """config/machine.yaml + detector.yaml: every parameter, the table's defaults."""
    import yaml  # here: ament's import order would want it after rotor_monitor

    doc = yaml.safe_load((REPO / 'config' / 'detector.yaml').read_text())
    machine = yaml.safe_load((REPO / 'config' / 'machine.yaml').read_text())
    params = dict(machine['/**']['ros__parameters'], **doc['detector']['ros__parameters'])
    assert set(params) == set(PARAM_BY_NAME)
    for name, value in params.items():
        assert value == PARAM_BY_NAME[name].default, name
    DetectorConfig.from_mapping(params)


def test_runtime_parameters_exclude_the_start_up_ones():
    """Topics, QoS, machine name and Rerun sinks are fixed at start-up."""
    for name in ('machine_name', 'reliable', 'qos_depth', 'publish_spectrum',
                 'publish_whirl') + tuple(p.name for p in PARAMS
                                          if p.name.startswith('rerun_')):
        assert name not in RUNTIME_PARAMS
    for name in ('mu', 'gamma', 'clearance_m', 'window_length', 'dry_whip_windows'):
        assert name in RUNTIME_PARAMS
