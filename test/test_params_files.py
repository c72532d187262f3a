# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The parameter files and tables are the ones the declarations make.

config/machine.yaml, config/sim.yaml, config/detector.yaml and the tables in README.md,
docs/sim.md and docs/detector.md are generated from the dataclass fields
(``python -m rotor_monitor.params.files``); ``--help`` lists every range.
"""

from pathlib import Path

import pytest

from rotor_monitor.core.machine import Machine
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.params.files import expected_files, NODES
from rotor_monitor.params.tables import help_lines, range_text, value_text
from rotor_monitor.sim.params import SimConfig

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize('rel', sorted(expected_files(REPO)))
def test_generated_file_is_up_to_date(rel):
    """Each file equals what the declarations give (else: python -m rotor_monitor.params.files)."""
    assert (REPO / rel).read_text() == expected_files(REPO)[rel], (
        f'{rel} is stale: run `python -m rotor_monitor.params.files` in the repository')


def test_yaml_files_read_back_to_the_defaults():
    """Loaded with PyYAML, machine.yaml + <node>.yaml give each node's defaults exactly."""
    import yaml  # here: ament's import order would want it after rotor_monitor

    machine = yaml.safe_load((REPO / 'config' / 'machine.yaml').read_text())
    assert list(machine) == ['/**']
    for name, config in NODES.items():
        own = yaml.safe_load((REPO / 'config' / f'{name}.yaml').read_text())
        assert list(own) == [name]
        values = dict(machine['/**']['ros__parameters'], **own[name]['ros__parameters'])
        assert values == config().as_dict(), name
        for key, value in values.items():
            assert type(value) is type(config.spec_by_name()[key].default), key


def test_machine_is_declared_once_for_both_nodes():
    """Both configurations carry the machine's fields with the same specs but run time."""
    names = Machine.field_names()
    for config in (SimConfig, DetectorConfig):
        specs = config.spec_by_name()
        for name in names:
            a, b = specs[name], DetectorConfig.spec_by_name()[name]
            assert (a.default, a.unit, a.lo, a.hi, a.description) == (
                b.default, b.unit, b.lo, b.hi, b.description)
    assert {n for n in names if SimConfig.spec_by_name()[n].runtime} == {'gamma', 'mu'}
    assert {n for n in names if not DetectorConfig.spec_by_name()[n].runtime} == {
        'machine_name'}


def test_help_lists_the_ranges_and_choices():
    """``--help`` lines: default, unit, range or choices, run-time flag, meaning."""
    lines = {ln.split(' = ')[0].strip(): ln for ln in help_lines(SimConfig.specs())}
    assert lines['speed_rpm'] == ('  speed_rpm = 2400.0 [rpm] [0, 1e+06] (run time): rotor '
                                  'speed of the constant profile (Ω = ω/ω2)')
    assert 'one of constant, ramp' in lines['profile']
    assert '[1, 65536]' in lines['block_size'] and 'run time' not in lines['block_size']
    assert range_text(SimConfig.spec_by_name()['noise_seed']) == '[0, 2147483647]'
    assert value_text(1e-6) == '1.0e-06' and value_text('a') == "'a'"
    assert value_text(True) == 'true'
