# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""launch/monitor.launch.py: what it starts, checked statically and, where launch is, live."""

import ast
import importlib.util
from pathlib import Path
import sys

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / 'launch' / 'monitor.launch.py'


def _node_calls():
    """Return the keyword arguments of each Node(...) call in the launch file (as AST)."""
    tree = ast.parse(LAUNCH_FILE.read_text())
    calls = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'Node':
            calls.append({kw.arg: kw.value for kw in node.keywords})
    return calls


def test_launch_file_starts_sim_and_detector_with_their_config():
    """Two launch_ros Nodes of this package, named like the yaml files' top-level keys."""
    calls = _node_calls()
    execs = sorted(ast.literal_eval(c['executable']) for c in calls)
    assert execs == ['detector', 'sim']
    for call in calls:
        assert ast.literal_eval(call['package']) == 'rotor_monitor'
        name = ast.literal_eval(call['name'])
        config = REPO / 'config' / f'{name}.yaml'
        assert config.is_file(), f'{config} (the launch file passes it) does not exist'
        # The node's name is the key the parameter file is written for.
        params = yaml.safe_load(config.read_text())
        assert list(params) == [name] and 'ros__parameters' in params[name], config
        assert f"'{name}.yaml'" in LAUNCH_FILE.read_text()
        # Both nodes get the one machine description first, then their own file.
        first = call['parameters'].elts[0]
        assert ast.literal_eval(first.args[0]) == 'machine_params'
    machine = yaml.safe_load((REPO / 'config' / 'machine.yaml').read_text())
    assert list(machine) == ['/**'] and 'ros__parameters' in machine['/**']
    assert "'machine.yaml'" in LAUNCH_FILE.read_text()


def test_launch_description_where_launch_is_installed(monkeypatch: pytest.MonkeyPatch):
    """Load it with launch itself: the Node actions and the parameter files resolve."""
    # launch_ros first: the repository's own launch/ folder is importable as a namespace
    # package named `launch` from the repository root.
    pytest.importorskip('launch_ros')
    import launch
    from launch_ros.actions import Node

    monkeypatch.setenv('AMENT_PREFIX_PATH', sys.prefix)
    spec = importlib.util.spec_from_file_location('monitor_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert isinstance(description, launch.LaunchDescription)
    nodes = [e for e in description.entities if isinstance(e, Node)]
    assert sorted(n.node_executable for n in nodes) == ['detector', 'sim']
    context = launch.LaunchContext()
    for entity in description.entities:
        if isinstance(entity, launch.actions.DeclareLaunchArgument):
            entity.visit(context)
    for arg in ('machine_params', 'sim_params', 'detector_params'):
        assert Path(context.launch_configurations[arg]).is_file()
