"""
The diagnostics wire format without ROS: levels, value text, one status, one array.

A :class:`Status` is a diagnostic_msgs/DiagnosticStatus as plain data and a
:class:`DiagnosticsReport` a DiagnosticArray; the cores build these, and
:func:`rotor_monitor.interface.messages.to_message` turns them into messages.  Levels are
plain ints with the values of diagnostic_msgs/DiagnosticStatus (OK 0, WARN 1, ERROR 2,
STALE 3); :func:`level_byte` turns them into the ``bytes`` that rclpy's message fields
hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from rotor_monitor.core.regimes import Regime

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}


def level_name(level: int) -> str:
    """Return 'OK', 'WARN', 'ERROR' or 'STALE' for a level int."""
    return LEVEL_NAMES.get(int(level), str(level))


def level_byte(level: int) -> bytes:
    """Return a level int as the ``bytes`` value of DiagnosticStatus.level in rclpy."""
    return bytes([int(level)])


def fmt(value: Any) -> str:
    """
    Format a value for a KeyValue or a message: plain numbers, lower-case bools.

    Floats (NumPy's too: ``repr(np.float64(1.5))`` is 'np.float64(1.5)' since NumPy 2)
    are written as Python writes a float, '1.5', 'nan', 'inf', in full precision.
    """
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.integer):
        return str(int(value))
    if isinstance(value, Regime):
        return value.value
    return str(value)


@dataclass
class Status:
    """
    One status, ready to become a diagnostic_msgs/DiagnosticStatus.

    Attributes
    ----------
    level : int
        OK, WARN, ERROR or STALE.
    name : str
        Status name.
    message : str
        One-line summary.
    hardware_id : str
        Machine name.
    values : list of (str, str)
        Key/values.

    """

    level: int
    name: str
    message: str
    hardware_id: str
    values: List[Tuple[str, str]] = field(default_factory=list)

    def value(self, key: str) -> Optional[str]:
        """Return the value of a key, or None."""
        for k, v in self.values:
            if k == key:
                return v
        return None


@dataclass
class DiagnosticsReport:
    """
    A diagnostic_msgs/DiagnosticArray as plain data.

    Attributes
    ----------
    stamp_ns : int
        Header stamp [ns].
    statuses : sequence of Status
        One per machine (or per part of a driver).

    """

    stamp_ns: int
    statuses: Sequence[Status]
