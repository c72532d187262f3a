# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
launch/monitor.launch.py: what it starts, checked statically and, where launch is, live.

Where launch_ros is installed (an apt ROS 2 with the package built by colcon), the launch
file of the source tree is loaded with the package found in the ament index as it is
(a sourced install space), and launched with an invalid argument.
"""

import ast
import importlib.util
import os
from pathlib import Path
import signal

import pytest
from rotor_monitor.ros.launch_args import launch_argument_problems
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


def _load_launch_file():
    """Import the launch file as a module (launch_ros must be importable)."""
    spec = importlib.util.spec_from_file_location('monitor_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launch_ros():
    """Import launch and launch_ros, or skip where they are not installed."""
    # launch_ros first: the repository's own launch/ folder is importable as a namespace
    # package named `launch` from the repository root.
    pytest.importorskip('launch_ros')
    import launch
    return launch


def test_launch_description_where_launch_is_installed():
    """Load it with launch itself: the Node actions and the parameter files resolve."""
    launch = _launch_ros()
    from ament_index_python.packages import get_package_share_directory
    from launch_ros.actions import Node

    # The package as the ament index has it (a colcon install space, or the venv).
    share = Path(get_package_share_directory('rotor_monitor'))
    description = _load_launch_file().generate_launch_description()
    assert isinstance(description, launch.LaunchDescription)
    nodes = [e for e in description.entities if isinstance(e, Node)]
    assert sorted(n.node_executable for n in nodes) == ['detector', 'sim']
    context = launch.LaunchContext()
    for entity in description.entities:
        if isinstance(entity, launch.actions.DeclareLaunchArgument):
            entity.visit(context)
    for arg in ('machine_params', 'sim_params', 'detector_params'):
        path = Path(context.launch_configurations[arg])
        assert path.is_file() and path.parent == share / 'config', path
    assert launch_argument_problems(context.launch_configurations) == []


def _processes_with_argument(text: str) -> list:
    """Return the pids of the processes whose command line has `text` as an argument."""
    pids = []
    for cmdline in Path('/proc').glob('[0-9]*/cmdline'):
        try:
            args = cmdline.read_bytes().split(b'\0')
        except OSError:  # the process has gone
            continue
        if text.encode() in args:
            pids.append(int(cmdline.parent.name))
    return pids


def test_invalid_argument_stops_the_launch_before_any_node_starts(tmp_path: Path):
    """use_sim_time:=maybe: launch fails, and no node was started (none is left behind)."""
    launch = _launch_ros()
    from launch.launch_description_sources import PythonLaunchDescriptionSource

    # A parameter file of this test only: a sim started with it is recognisable.
    sim_params = tmp_path / 'sim.yaml'
    sim_params.write_text((REPO / 'config' / 'sim.yaml').read_text())
    service = launch.LaunchService(noninteractive=True)
    service.include_launch_description(launch.actions.IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(LAUNCH_FILE)),
        launch_arguments={'use_sim_time': 'maybe', 'sim_params': str(sim_params)}.items()))
    code = service.run()
    orphans = _processes_with_argument(str(sim_params))
    for pid in orphans:
        os.kill(pid, signal.SIGKILL)
    assert orphans == [], 'the sim was started although an argument was invalid'
    assert code != 0


# -- the argument check itself (no launch needed) -----------------------------------------

def _defaults(**changes: str) -> dict:
    """Launch configurations with the repository's parameter files, as launch sets them."""
    values = {'machine_params': str(REPO / 'config' / 'machine.yaml'),
              'sim_params': str(REPO / 'config' / 'sim.yaml'),
              'detector_params': str(REPO / 'config' / 'detector.yaml'),
              'with_sim': 'true', 'use_sim_time': 'false'}
    values.update(changes)
    return values


def test_default_arguments_are_valid():
    """The shipped parameter files and the default booleans pass."""
    assert launch_argument_problems(_defaults()) == []
    assert launch_argument_problems(_defaults(with_sim='False', use_sim_time='1')) == []


@pytest.mark.parametrize('name', ['use_sim_time', 'with_sim'])
@pytest.mark.parametrize('value', ['maybe', '', 'yes please'])
def test_a_boolean_that_is_neither_true_nor_false_is_named(name: str, value: str):
    """One problem, naming the argument and its value."""
    problems = launch_argument_problems(_defaults(**{name: value}))
    assert problems == [f'{name}:={value}: must be true or false']


def test_parameter_files_must_exist_and_be_parameter_files(tmp_path: Path):
    """Missing, unparsable and non-parameter YAML files are each named."""
    broken = tmp_path / 'broken.yaml'
    broken.write_text('sim: [\n')
    plain = tmp_path / 'plain.yaml'
    plain.write_text('speed_rpm: 1200.0\n')  # no <node>: ros__parameters:
    problems = launch_argument_problems(_defaults(
        machine_params=str(tmp_path / 'missing.yaml'), sim_params=str(broken),
        detector_params=str(plain)))
    assert len(problems) == 3, problems
    assert problems[0] == f'machine_params:={tmp_path / "missing.yaml"}: no such file'
    assert problems[1].startswith(f'sim_params:={broken}: not a readable YAML file')
    assert problems[2].startswith(f'detector_params:={plain}: not a ROS parameter file')


def test_sim_params_unused_without_the_sim(tmp_path: Path):
    """with_sim:=false: the sim's parameter file is not needed."""
    missing = str(tmp_path / 'missing.yaml')
    assert launch_argument_problems(_defaults(with_sim='false', sim_params=missing)) == []
    assert launch_argument_problems(_defaults(sim_params=missing)) != []
