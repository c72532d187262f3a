# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The probes' linear range (issue 12, item 7), ROS-free.

The sim clips, its driver says NOT OK, the detector flags the clipped samples and
classifies no window that holds one.

The truth is the core's exact run projected by the documented probe formula
(rotor_monitor.sim.probes), computed here without the sim's probe model.
"""

from typing import List, Tuple

import numpy as np
import pytest

from rotor_monitor.detector.core import DetectorCore
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.interface.diagnostics import ERROR, OK
from rotor_monitor.interface.probe_stream import ProbeBlock
from rotor_monitor.sim.core import SimCore
from rotor_monitor.sim.params import SimConfig
from rotor_monitor.viz import RerunLogger
from test_sim_core import _offline  # noqa: I100 - the documented probe formula, offline

#: An 8 mm probe: linear over 2 mm, gapped at the middle (±1 mm).
RANGE_8MM = 2.0e-3
BLOCK = 1024


def _probe_block(b) -> ProbeBlock:
    rows = b.rows.copy()
    return ProbeBlock(b.stamp_ns, rows[:, 0], b.stamp_ns * 1e-9 + rows[:, 0], rows[:, 1],
                      rows[:, 2], rows[:, 3])


class _Detector:
    """A DetectorCore on the given machine; records its logs and each analysed window."""

    def __init__(self, machine: SimConfig) -> None:
        params = {n: getattr(machine, n) for n in machine.machine.field_names()}
        # The orbit setpoints out of reach: this test is about the regimes and the fault.
        self.core = DetectorCore(DetectorConfig(**params, rerun_mode='off',
                                                friction_estimation=False,
                                                orbit_alert_ratio=99.0,
                                                orbit_danger_ratio=100.0),
                                 lambda topic, msg: None,
                                 lambda lvl, txt: self.logs.append((lvl, txt)),
                                 rerun=RerunLogger('off'), clock=lambda: 0.0)
        self.logs: List[Tuple[int, str]] = []
        self.spans: List[Tuple[float, float]] = []  # first and last sample of each window
        analyse = self.core._analyse

        def spy(w, now):
            self.spans.append((float(w.t[0]), float(w.t[-1])))
            analyse(w, now)
        self.core._analyse = spy

    def take(self, blocks: List[ProbeBlock]) -> int:
        return sum(self.core.take_block(b, 0.0) for b in blocks)


@pytest.mark.parametrize('case', ['clipping', 'inside'])
def test_probe_range_clips_flags_and_keeps_clipped_windows_unclassified(case):
    """
    An 8 mm probe on the default machine: its dry whip at 2400 rpm (1.8 mm) clips.

    Clipping: every reading is the unclipped truth clipped at ±1 mm, so those beyond equal
    the limit exactly; the driver is ERROR (NOT OK) with the counts; the detector reports
    ERROR 'probe_clipped' and analyses no window. Inside the range (the forward orbit at
    the same speed, 0.28 mm): readings identical to the truth, driver OK, regimes found.
    """
    whirl = 'backward' if case == 'clipping' else 'forward'
    cfg = SimConfig(probe_linear_range_m=RANGE_8MM, initial_whirl=whirl, block_size=BLOCK,
                    rate_factor=0.0, noise_seed=3)
    logs: List[Tuple[int, str]] = []
    sim = SimCore(cfg, log=lambda lvl, txt: logs.append((lvl, txt)))
    truth, _ = _offline(cfg, 12, np.random.default_rng(cfg.noise_seed))
    blocks, clipped_total = [], 0
    for _, x, y in truth:
        b = sim.next_block()
        for col, expected in ((1, x), (2, y)):
            assert np.array_equal(b.rows[:, col], np.clip(expected, -1e-3, 1e-3))
        clipped_total += int(np.count_nonzero(np.abs(x) > 1e-3)
                             + np.count_nonzero(np.abs(y) > 1e-3))
        assert int(sim.probes.clipped.sum()) == int(np.count_nonzero(np.abs(x) > 1e-3)
                                                    + np.count_nonzero(np.abs(y) > 1e-3))
        blocks.append(_probe_block(b))
    status = sim.driver_status('sim: driver')
    values = dict(status.values)
    det = _Detector(cfg)
    windows = det.take(blocks)
    faults = det.core.faults.records
    if case == 'clipping':
        assert clipped_total > 0
        assert max(np.max(np.abs(b.x)) for b in blocks) == 1e-3  # at the limit, not beyond
        assert status.level == ERROR and 'NOT OK' in status.message
        assert values['probes_ok'] == 'false' and int(values['clipped_samples_x']) > 0
        assert any(lvl == ERROR and 'NOT OK' in txt for lvl, txt in logs)
        assert windows == 0 and det.spans == [] and det.core.status.last is None
        assert 'probe_clipped' in faults and faults['probe_clipped'].level == ERROR
        assert any(lvl == ERROR and 'linear range' in txt for lvl, txt in det.logs)
        assert det.core.current_status().level == ERROR
    else:
        assert clipped_total == 0
        assert status.level == OK and values['probes_ok'] == 'true'
        assert windows > 0 and 'probe_clipped' not in faults
        assert det.core.status.last.regime.value != 'undetermined'


def test_no_window_spans_a_clipped_block():
    """Clean blocks, then blocks with clipped readings, then clean again (by hand)."""
    cfg = SimConfig(probe_linear_range_m=RANGE_8MM, initial_whirl='forward',
                    block_size=BLOCK, rate_factor=0.0)
    sim = SimCore(cfg)
    blocks = [_probe_block(sim.next_block()) for _ in range(24)]
    bad = range(9, 12)
    for k in bad:  # a probe reading held at the limit, as a saturated driver outputs it
        blocks[k].x[100:300] = 1e-3
    det = _Detector(cfg)
    assert det.take(blocks) > 0
    lo, hi = blocks[bad[0]].t[0], blocks[bad[-1]].t[-1]
    assert det.spans and all(end < lo or start > hi for start, end in det.spans)
    assert any(start > hi for start, _ in det.spans)  # windows again after the clipping
    assert det.core.faults.records['probe_clipped'].count == len(bad)


def test_default_range_leaves_the_default_machine_unclipped():
    """The default (a 25 mm probe, 12.7 mm) covers the default machine's fastest dry whip."""
    cfg = SimConfig(speed_rpm=5200.0, mu=0.3, block_size=BLOCK, rate_factor=0.0)
    sim = SimCore(cfg)
    for _ in range(20):
        sim.next_block()
        assert not sim.probes.clipped.any()
    assert dict(sim.driver_status('d').values)['probes_ok'] == 'true'
