# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""The detector's status rules (rotor_monitor.detector.status): levels, dry whip, stale."""

import pytest

from rotor_monitor.core.regimes import Regime
from rotor_monitor.detector.faults import FaultTracker
from rotor_monitor.detector.report import WindowReport
from rotor_monitor.detector.status import StatusBuilder
from rotor_monitor.interface.diagnostics import DiagnosticsReport, ERROR, OK, STALE, WARN
from rotor_monitor.interface.messages import DiagnosticStatus, to_message


def _summary(regime: Regime, **kw) -> WindowReport:
    return WindowReport(stamp_s=1.0, regime=regime, **kw)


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


def test_warning_clauses_raise_ok_to_warn_but_not_stale_or_error():
    """A warning (e.g. the typed-μ check) lifts OK to WARN and is named; never lowers."""
    sb = StatusBuilder('m', 'detector: m', stale_timeout_s=2.0)
    sb.update(_summary(Regime.NO_CONTACT, mu_used=0.25, mu_source='estimate'))
    st = sb.status(10.0, 9.9, warnings=['typed mu 0.500 is far outside'])
    assert st.level == WARN and st.message.endswith('; typed mu 0.500 is far outside')
    assert st.value('mu_source') == 'estimate' and st.value('mu_used') == '0.25'
    assert sb.status(10.0, 5.0, warnings=['w']).level == STALE
    ft = FaultTracker()
    ft.report('malformed_non_finite', 'x[3] is nan', 10.0)
    assert sb.status(10.0, 9.9, ft.active(10.0), warnings=['w']).level == ERROR


def test_diagnostic_array_assembly():
    """to_message: stamp, bytes levels from the message constants, key/values."""
    sb = StatusBuilder('pump', 'detector: pump')
    sb.update(_summary(Regime.STICK_SLIP, tau_rel=0.62))
    arr = to_message(DiagnosticsReport(1_500_000_123, [sb.status(1.0, 0.9)]))
    assert arr.header.stamp.sec == 1 and arr.header.stamp.nanosec == 500_000_123
    s = arr.status[0]
    assert s.level == DiagnosticStatus.WARN and s.hardware_id == 'pump'
    assert {kv.key: kv.value for kv in s.values}['tau_rel'] == '0.62'
