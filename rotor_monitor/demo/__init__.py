"""
The demo: sim and detector as two processes over DDS, and a summary of what they said.

:mod:`~rotor_monitor.demo.run` (scenarios, the run, ``python -m rotor_monitor.demo``),
:mod:`~rotor_monitor.demo.processes` (nodes as OS processes, the way ``ros2 run`` starts
them, and a /diagnostics listener), :mod:`~rotor_monitor.demo.summary` (regime segments
and agreement), :mod:`~rotor_monitor.demo.recording` (checks of the .rrd file).
"""

from rotor_monitor.demo.recording import recording_contents, verify_recording
from rotor_monitor.demo.run import main, ros_args, SCENARIOS, warm_up
from rotor_monitor.demo.summary import (agreement, regime_segments, Report, report_source,
                                        split_reports, STALE_LEVEL)

__all__ = ['Report', 'SCENARIOS', 'STALE_LEVEL', 'agreement', 'main', 'recording_contents',
           'regime_segments', 'report_source', 'ros_args', 'split_reports',
           'verify_recording', 'warm_up']
