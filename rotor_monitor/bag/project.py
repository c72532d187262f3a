"""
The one place where :mod:`rotor_monitor.bag` imports the rest of the package.

Everything the bag package uses of the detector, the sim, the wire formats and the
demo's summary is imported here, so that a move of those modules changes only this file.
"""

from rotor_monitor.demo.summary import agreement, format_segments, regime_segments, Report
from rotor_monitor.detector.core import DetectorCore
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.detector.params import PARAM_BY_NAME as DETECTOR_PARAMS
from rotor_monitor.interface.diagnostics import DiagnosticsReport, level_name
from rotor_monitor.interface.messages import (encode_rows, make_rotor_state, status_message,
                                              to_message)
from rotor_monitor.sim.core import SimCore
from rotor_monitor.sim.params import PARAM_BY_NAME as SIM_PARAMS
from rotor_monitor.sim.params import SimConfig
from rotor_monitor.sim.truth import truth_status
from rotor_monitor.viz import RerunLogger

__all__ = [
    'agreement', 'DETECTOR_PARAMS', 'DetectorConfig', 'DetectorCore', 'DiagnosticsReport',
    'encode_rows', 'format_segments', 'level_name', 'make_rotor_state', 'regime_segments',
    'Report', 'RerunLogger', 'SIM_PARAMS', 'SimConfig', 'SimCore', 'status_message',
    'to_message', 'truth_status',
]
