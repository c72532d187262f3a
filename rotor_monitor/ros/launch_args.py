"""
The arguments of ``launch/monitor.launch.py``, checked before any node starts.

launch itself checks a boolean only where it uses it (``IfCondition``, a typed
``ParameterValue``), i.e. while it starts the nodes: ``use_sim_time:=maybe`` failed after
the sim had started and left it running. The launch file calls
:func:`launch_argument_problems` first and refuses the launch with every problem named.
Only the standard library and PyYAML are imported here (no launch, no rclpy).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Mapping

import yaml

#: Boolean arguments: the spellings both ``IfCondition`` and a bool ``ParameterValue``
#: accept (case-insensitive).
BOOLEAN_ARGUMENTS = ('with_sim', 'use_sim_time')
BOOLEAN_VALUES = ('true', 'false', '1', '0')
#: Parameter-file arguments, and the boolean argument that decides whether each is used.
FILE_ARGUMENTS = {'machine_params': None, 'sim_params': 'with_sim', 'detector_params': None}


def is_true(value: str) -> bool:
    """Return the meaning of a valid boolean launch argument ('true' or '1')."""
    return value.strip().lower() in ('true', '1')


def _file_problem(name: str, path: str) -> str:
    """Return why a parameter file cannot be used ('' if it can)."""
    p = Path(path).expanduser()
    if not p.is_file():
        return f'{name}:={path}: no such file'
    try:
        content = yaml.safe_load(p.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        reason = ' '.join(str(exc).split())
        return f'{name}:={path}: not a readable YAML file ({reason})'
    if not isinstance(content, dict) or not all(
            isinstance(v, dict) and 'ros__parameters' in v for v in content.values()):
        return (f'{name}:={path}: not a ROS parameter file (expected <node or /**>: '
                'ros__parameters: ...)')
    return ''


def launch_argument_problems(values: Mapping[str, str]) -> List[str]:
    """
    Check the values of the launch arguments.

    Parameters
    ----------
    values : mapping of str to str
        The launch configurations (argument name -> value as given or defaulted).

    Returns
    -------
    list of str
        One line per problem, naming the argument and its value; empty if all are valid.

    """
    problems = []
    for name in BOOLEAN_ARGUMENTS:
        value = values.get(name, '')
        if value.strip().lower() not in BOOLEAN_VALUES:
            problems.append(f'{name}:={value}: must be true or false')
    for name, used_if in FILE_ARGUMENTS.items():
        if used_if is not None and not is_true(values.get(used_if, 'true')):
            continue
        problem = _file_problem(name, values.get(name, ''))
        if problem:
            problems.append(problem)
    return problems
