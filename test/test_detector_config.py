# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Detector parameters and status rules.

Every parameter refuses wrong types and ranges, combinations are checked,
config/detector.yaml matches the table, and the status helpers follow their rules.
"""

import math
from pathlib import Path

import pytest

from rotor_monitor.core.regimes import Regime
from rotor_monitor.detector_node import (ConfigError, DetectorConfig, PARAM_BY_NAME, PARAMS,
                                         RUNTIME_PARAMS)
from rotor_monitor.diagnostics import (ERROR, FaultTracker, make_diagnostic_array, OK,
                                       STALE, StatusBuilder, WARN, WindowSummary)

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
    """config/detector.yaml: the node's key, every parameter, the table's defaults."""
    import yaml  # here: ament's import order would want it after rotor_monitor

    doc = yaml.safe_load((REPO / 'config' / 'detector.yaml').read_text())
    params = doc['detector']['ros__parameters']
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


# ------------------------------------------------------------------ status helpers

def _summary(regime: Regime, **kw) -> WindowSummary:
    return WindowSummary(stamp_s=1.0, regime=regime, **kw)


def test_fault_tracker_logs_once_per_episode_then_throttles():
    """First occurrence logs; repeats within the throttle count silently; hold ends it."""
    ft = FaultTracker(hold_s=5.0, log_throttle_s=10.0)
    assert ft.report('stamp_gap', 'a', 0.0) == 'input fault stamp_gap: a'
    assert ft.report('stamp_gap', 'b', 1.0) is None
    assert ft.report('stamp_gap', 'c', 2.0) is None
    assert [r.kind for r in ft.active(3.0)] == ['stamp_gap']
    line = ft.report('stamp_gap', 'd', 10.5)  # still the same episode, throttle over
    assert line == 'input fault stamp_gap: d (2 more since the last report)'
    assert ft.active(15.4) and not ft.active(15.6)
    assert ft.report('stamp_gap', 'e', 30.0) == 'input fault stamp_gap: e'  # new episode
    assert ft.records['stamp_gap'].count == 5 and ft.records['stamp_gap'].episode_count == 1
    assert ft.report('malformed_fields', 'x', 30.0) is not None  # kinds are independent
    act = ft.active(30.0)
    assert [r.kind for r in act] == ['malformed_fields', 'stamp_gap']  # ERROR first
    assert act[0].level == ERROR and act[1].level == WARN
    assert ft.total() == 6


@pytest.mark.parametrize('regime, want', [
    (Regime.NO_CONTACT, OK), (Regime.INTERMITTENT_RUB, WARN), (Regime.FORWARD_RUB, WARN),
    (Regime.BACKWARD_SLIP, WARN), (Regime.CONTINUOUS_CROSSING, WARN),
    (Regime.STICK_SLIP, WARN), (Regime.UNDETERMINED, WARN)])
def test_regime_levels(regime, want):
    """OK without contact, WARN for rub and stick–slip (and undetermined)."""
    sb = StatusBuilder('m', 'detector: m')
    sb.update(_summary(regime, tau_rel=0.4))
    st = sb.status(10.0, 9.9)
    assert st.level == want and st.value('regime') == regime.value


def test_dry_whip_turns_error_after_n_consecutive_windows():
    """Pure rolling is WARN for n − 1 windows, ERROR from the n-th; any other resets it."""
    sb = StatusBuilder('m', 'detector: m', dry_whip_windows=3)
    levels = []
    for regime in (Regime.PURE_ROLLING,) * 4 + (Regime.STICK_SLIP, Regime.PURE_ROLLING):
        sb.update(_summary(regime, whirl_hz=-95.9))
        levels.append(sb.status(10.0, 9.99).level)
    assert levels == [WARN, WARN, ERROR, ERROR, WARN, WARN]
    sb.update(_summary(Regime.PURE_ROLLING, whirl_hz=-95.9))
    sb.update(_summary(Regime.PURE_ROLLING, whirl_hz=-95.9))
    st = sb.status(10.0, 9.99)
    assert st.level == ERROR and 'sustained dry whip' in st.message and '-95.9 Hz' in st.message


def test_stale_and_faults_in_the_status():
    """STALE after the timeout (before data too); an active fault raises and is named."""
    sb = StatusBuilder('m', 'detector: m', stale_timeout_s=2.0)
    assert sb.status(0.0, None).level == STALE
    sb.update(_summary(Regime.NO_CONTACT))
    assert sb.status(10.0, 9.0).level == OK
    st = sb.status(10.0, 7.5)
    assert st.level == STALE and 'no block for 2.5 s' in st.message
    ft = FaultTracker()
    ft.report('malformed_non_finite', 'x[3] is nan', 10.0)
    st = sb.status(10.0, 9.5, ft.active(10.0))
    assert st.level == ERROR and 'malformed_non_finite: x[3] is nan' in st.message
    assert st.value('fault_malformed_non_finite') == '1x: x[3] is nan'


def test_diagnostic_array_assembly():
    """make_diagnostic_array: stamp, bytes levels from the message constants, key/values."""
    from rotor_monitor.detector_node import DiagnosticStatus

    sb = StatusBuilder('pump', 'detector: pump')
    sb.update(_summary(Regime.STICK_SLIP, tau_rel=0.62))
    arr = make_diagnostic_array(1_500_000_123, [sb.status(1.0, 0.9)])
    assert arr.header.stamp.sec == 1 and arr.header.stamp.nanosec == 500_000_123
    s = arr.status[0]
    assert s.level == DiagnosticStatus.WARN and s.hardware_id == 'pump'
    assert {kv.key: kv.value for kv in s.values}['tau_rel'] == '0.62'
