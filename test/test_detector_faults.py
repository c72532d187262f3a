# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""Input faults of the detector (rotor_monitor.detector.faults): episodes and throttling."""

from rotor_monitor.detector.faults import FaultTracker
from rotor_monitor.interface.diagnostics import ERROR, WARN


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
