# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""The cores import without ROS: rclpy and every *_msgs package blocked in a fresh interpreter."""

import json
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
# Importable with no ROS at all: the model, the signal processing, both cores, the wire
# formats except the message builders, the parameters and the demo's summary.
ROS_FREE = ['rotor_monitor.core', 'rotor_monitor.core.machine', 'rotor_monitor.dsp',
            'rotor_monitor.sim.core', 'rotor_monitor.detector.core',
            'rotor_monitor.interface.probe_stream', 'rotor_monitor.interface.spectrum',
            'rotor_monitor.interface.diagnostics', 'rotor_monitor.params.files',
            'rotor_monitor.demo.summary', 'rotor_monitor.viz',
            'rotor_monitor.viz.screenshot']
# A meta path finder that refuses ROS: what an interpreter without ROS would do.
PROBE = r"""
import importlib, json, sys

class NoRos:
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top in ('rclpy', 'rcl_interfaces', 'rosidl_runtime_py', 'launch', 'launch_ros') \
                or top.endswith('_msgs') or top.endswith('_interfaces'):
            raise ImportError(f'{name} is blocked (no ROS)')
        return None

sys.meta_path.insert(0, NoRos())
result = {}
for module in sys.argv[1:]:
    try:
        importlib.import_module(module)
        result[module] = 'ok'
    except ImportError as exc:
        result[module] = f'ImportError: {exc}'
print(json.dumps(result))
"""


def _run(modules):
    proc = subprocess.run([sys.executable, '-c', PROBE, *modules], capture_output=True,
                          text=True, timeout=300, cwd=REPO, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize('module', ROS_FREE)
def test_module_imports_with_ros_blocked(module):
    """Each ROS-free module imports in an interpreter where no ROS package can be found."""
    assert _run([module]) == {module: 'ok'}


def test_the_block_is_real():
    """The same probe refuses the node modules and the message builders."""
    got = _run(['rotor_monitor.sim.node', 'rotor_monitor.detector.node',
                'rotor_monitor.interface.messages', 'rclpy'])
    assert all(v.startswith('ImportError') for v in got.values()), got
