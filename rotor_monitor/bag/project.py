"""
The one place where :mod:`rotor_monitor.bag` imports the rest of the package.

The detector, the sim and the stream codec are being moved into folders; everything the
bag package needs from them is imported here, so that a move changes only this module.
"""

from rotor_monitor.demo import agreement, format_segments, regime_segments, Report
from rotor_monitor.detector_node import DetectorConfig, DetectorCore
from rotor_monitor.detector_node import PARAM_BY_NAME as DETECTOR_PARAMS
from rotor_monitor.diagnostics import level_name
from rotor_monitor.rerun_log import RerunLogger
from rotor_monitor.sim_config import PARAM_BY_NAME as SIM_PARAMS
from rotor_monitor.sim_config import SimConfig, SpeedProfile
from rotor_monitor.sim_signals import ground_truth, ProbeModel, TRUTH_KEYS
from rotor_monitor.stream import encode_rows, FRAME_ID, make_rotor_state

__all__ = [
    'agreement', 'DETECTOR_PARAMS', 'DetectorConfig', 'DetectorCore', 'FRAME_ID', 'ProbeModel',
    'RerunLogger', 'Report', 'SIM_PARAMS', 'SimConfig', 'SpeedProfile', 'TRUTH_KEYS',
    'encode_rows', 'format_segments', 'ground_truth', 'level_name', 'make_rotor_state',
    'regime_segments',
]
