"""
Message definitions, type hashes and offered QoS profiles, as rosbag2 stores them.

rosbag2 (Jazzy, ``rosbag2_cpp::LocalMessageDefinitionSource``) stores for each topic type
the text of its ``.msg`` file from ``<share>/<package>/msg/`` followed by each dependency
not yet written, depth first, in sorted order, each after a delimiter line of 80 ``=``
and ``MSG: <package>/<Type>``; the schema encoding is ``ros2msg``.  A dependency is every
field type that is not a primitive (a type without a package belongs to the package of
the file).  :func:`message_definition` repeats that algorithm on the same files, found
through the ament index as rosbag2 finds them (the PyPI ROS wheels install them into the
environment's ``share``).

The recorder also stores the QoS each publisher offered, as discovered over DDS: history
and depth are not part of discovery (``unknown``, 0), the durations are infinite.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import json
import os
from pathlib import Path
import re
import sys
from typing import Dict, List, Sequence, Set

import yaml

#: Schema encoding of ``.msg`` definitions in MCAP (ros2 profile).
SCHEMA_ENCODING = 'ros2msg'
#: Message encoding of ROS 2 messages in MCAP.
MESSAGE_ENCODING = 'cdr'
_TYPE_NAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
# The field-type pattern of rosbag2's MSG_FIELD_TYPE_REGEX.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8',
                         'int16', 'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'})
_DELIMITER = '=' * 80 + '\n'
#: rmw's infinite duration (RMW_DURATION_INFINITE) as rosbag2 writes it.
INFINITE = {'sec': 9223372036, 'nsec': 854775807}


class DefinitionNotFound(LookupError):
    """A message type whose interface file is not installed."""


def _share_dirs() -> List[Path]:
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)  # the ROS wheels install share/ into the environment
    return [Path(p) / 'share' for p in dict.fromkeys(prefixes)]


def interface_file(type_name: str, extension: str) -> Path:
    """
    Find the installed interface file of a message type.

    Parameters
    ----------
    type_name : str
        ``package/Type`` or ``package/msg/Type``.
    extension : str
        ``'.msg'`` or ``'.json'`` (the type description with the type hashes).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    DefinitionNotFound
        If the name is not understood or no prefix has the file.

    """
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise DefinitionNotFound(f'message type name {type_name!r} not understood')
    package, name = match.groups()
    for share in _share_dirs():
        path = share / package / 'msg' / f'{name}{extension}'
        if path.is_file():
            return path
    raise DefinitionNotFound(f'no {name}{extension} of package {package!r} in '
                             f'{", ".join(str(s) for s in _share_dirs())}')


def _dependencies(text: str, package: str) -> Set[str]:
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return deps


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """
    Return the full message definition of a type as rosbag2 stores it (``ros2msg``).

    Parameters
    ----------
    type_name : str
        e.g. ``'sensor_msgs/msg/PointCloud2'``.

    Returns
    -------
    str
        The type's ``.msg`` text and those of its dependencies (see the module docstring).

    Raises
    ------
    DefinitionNotFound
        If an interface file is missing.

    """
    seen: Set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFound(f'recursion too deep resolving {type_name}')
        text = interface_file(name, '.msg').read_text(encoding='utf-8')
        out = text
        for dep in sorted(_dependencies(text, _TYPE_NAME.match(name).group(1))):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + _DELIMITER + f'MSG: {dep}\n' + append(dep, depth - 1)
        return out

    return append(type_name, 50)


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """
    Return the type description hash (``RIHS01_...``) of an installed message type.

    It is what a publisher announces in discovery and rosbag2 stores as
    ``type_description_hash``; '' if the installed files do not carry one.
    """
    try:
        data = json.loads(interface_file(type_name, '.json').read_text(encoding='utf-8'))
    except (DefinitionNotFound, ValueError, OSError):
        return ''
    full = type_name if '/msg/' in type_name else type_name.replace('/', '/msg/', 1)
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full:
            return str(entry.get('hash_string', ''))
    return ''


@dataclass(frozen=True)
class OfferedQos:
    """
    The QoS of one publisher as a rosbag2 recorder discovers it.

    Attributes
    ----------
    reliable : bool
        Reliability: reliable or best effort.
    transient_local : bool
        Durability: transient local or volatile.

    """

    reliable: bool = True
    transient_local: bool = False

    def as_dict(self) -> Dict[str, object]:
        """Return the profile as rosbag2 writes it (metadata version 9: policy names)."""
        return {
            'history': 'unknown',
            'depth': 0,
            'reliability': 'reliable' if self.reliable else 'best_effort',
            'durability': 'transient_local' if self.transient_local else 'volatile',
            'deadline': dict(INFINITE),
            'lifespan': dict(INFINITE),
            'liveliness': 'automatic',
            'liveliness_lease_duration': dict(INFINITE),
            'avoid_ros_namespace_conventions': False,
        }


def qos_profiles_yaml(profiles: Sequence[OfferedQos]) -> str:
    """Return the ``offered_qos_profiles`` channel metadata string (a YAML sequence)."""
    return yaml.safe_dump([p.as_dict() for p in profiles], sort_keys=False,
                          default_flow_style=False)
