"""
Which file of the repository holds which parameter table, made from the declarations.

``python -m rotor_monitor.params.files [REPO]`` rewrites them; test_params_files checks
that they are up to date.  The files: config/machine.yaml (section ``/**``: every node
given the file reads it, so the sim and the detector describe one machine),
config/sim.yaml and config/detector.yaml (each node's own parameters), and the tables in
README.md, docs/sim.md and docs/detector.md between ``<!-- PARAMS name -->`` and
``<!-- /PARAMS -->``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
import sys
from typing import Dict, List, Optional, Sequence, Type

from rotor_monitor.core.machine import Machine
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.params.spec import ParamConfig, ParamSpec
from rotor_monitor.params.tables import markdown_table, replace_between, yaml_text
from rotor_monitor.sim.params import SimConfig

NODES: Dict[str, Type[ParamConfig]] = {'sim': SimConfig, 'detector': DetectorConfig}

_HEADERS = {
    'machine': [
        'The monitored machine, for every node given this file (the sim and the detector):',
        '  ros2 run rotor_monitor sim --ros-args --params-file <share>/config/machine.yaml',
        "The machine in SI plus the model's coefficients (docs/model.md); defaults: the",
        "paper's base set (beta 0.04, zeta 0.05, gamma 0.05, mu 0.2, R0 1.05, Rd 21) on",
        'f_n = 100 Hz and e = 0.2 mm, probes at 45/135 deg. (run time) marks what a node may',
        'change while it runs: the detector all but machine_name, the sim mu and gamma.',
        'Generated from rotor_monitor.core.machine.Machine:',
        '  python -m rotor_monitor.params.files',
    ],
    'sim': [
        'Parameters of the sim node (simulated proximity-probe driver), see docs/sim.md;',
        'the machine is in machine.yaml:',
        '  ros2 run rotor_monitor sim --ros-args --params-file <share>/config/machine.yaml \\',
        '      --params-file <share>/config/sim.yaml',
        '(run time) marks the parameters that `ros2 param set` may change while it runs.',
        'Generated from rotor_monitor.sim.params.SimConfig: python -m rotor_monitor.params.files',
    ],
    'detector': [
        'Parameters of the detector node (rub and backward-whirl monitor), see',
        'docs/detector.md; the machine is in machine.yaml:',
        '  ros2 run rotor_monitor detector --ros-args \\',
        '      --params-file <share>/config/machine.yaml \\',
        '      --params-file <share>/config/detector.yaml',
        '(run time) marks the parameters that `ros2 param set` may change while it runs (the',
        'analysis window restarts); the others are read at start-up only.',
        'Generated from rotor_monitor.detector.params.DetectorConfig:',
        '  python -m rotor_monitor.params.files',
    ],
}


def own_specs(config: Type[ParamConfig]) -> List[ParamSpec]:
    """Return a node's parameters without the machine's."""
    machine = set(Machine.field_names())
    return [s for s in config.specs() if s.name not in machine]


def machine_specs() -> List[ParamSpec]:
    """Return the machine parameters (as the detector declares them: all run time)."""
    machine = set(Machine.field_names())
    return [s for s in DetectorConfig.specs() if s.name in machine]


def yaml_files() -> Dict[str, str]:
    """Return config/<name>.yaml's text by path relative to the repository."""
    out = {'config/machine.yaml': yaml_text('/**', _machine_yaml_specs(),
                                            _HEADERS['machine'])}
    for name, config in NODES.items():
        out[f'config/{name}.yaml'] = yaml_text(name, own_specs(config), _HEADERS[name])
    return out


def _machine_yaml_specs() -> List[ParamSpec]:
    # The header says per node what is run time; the lines carry no flag.
    return [replace(s, runtime=False) for s in machine_specs()]


def tables() -> Dict[str, str]:
    """Return the Markdown table of each ``<!-- PARAMS name -->`` marker."""
    sim_rt = set(SimConfig.runtime_names())
    det_rt = set(DetectorConfig.runtime_names())
    specs = machine_specs()
    machine_rt = [', '.join(n for n, rt in (('sim', sim_rt), ('detector', det_rt))
                            if s.name in rt) or 'no' for s in specs]
    out = {'machine': markdown_table(specs, machine_rt)}
    for name, config in NODES.items():
        own = own_specs(config)
        out[name] = markdown_table(own, ['yes' if s.runtime else 'no' for s in own])
    return out


#: Files with tables, and the markers they hold.
TABLE_FILES = {'README.md': ('machine',), 'docs/sim.md': ('sim',),
               'docs/detector.md': ('detector',)}


def expected_files(repo: Path) -> Dict[str, str]:
    """Return every generated file's expected text, by path relative to ``repo``."""
    out = yaml_files()
    made = tables()
    for rel, names in TABLE_FILES.items():
        text = (repo / rel).read_text()
        for name in names:
            text = replace_between(text, f'<!-- PARAMS {name} -->', '<!-- /PARAMS -->',
                                   made[name])
        out[rel] = text
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Rewrite the generated files of the repository given (default: the working dir)."""
    parser = argparse.ArgumentParser(
        prog='python -m rotor_monitor.params.files',
        description='Rewrite the parameter files and tables generated from the declarations.')
    parser.add_argument('repo', nargs='?', default='.', help='repository root (default: .)')
    repo = Path(parser.parse_args(argv).repo)
    if not (repo / 'package.xml').is_file():
        parser.error(f'{repo} is not the repository root (no package.xml)')
    for rel, text in expected_files(repo).items():
        path = repo / rel
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
            print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
