"""
ROS-free signal processing for the rub / backward-whirl monitor (numpy and scipy only).

Probe readings → shaft orbit (:mod:`.geometry`), sliding windows (:mod:`.windows`),
full spectrum and cascade (:mod:`.spectrum`), 1X orbit and clearance (:mod:`.orbit`),
contact kinematics R, φ', V_rel (:mod:`.kinematics`), slow-roll runout compensation
(:mod:`.runout`), the nanosecond time base (:mod:`.timebase`), the regime with a
confidence and the analytic check (:mod:`.regime`), and the precomputed per-window
pipeline (:mod:`.analyzer`).  Conventions are described in docs/dsp.md.
"""

from rotor_monitor.dsp.analyzer import (AnalyzerConfig, SpectrumLines, WindowAnalyzer,
                                        WindowResult)
from rotor_monitor.dsp.geometry import ProbePair
from rotor_monitor.dsp.kinematics import Kinematics, KinematicsEstimator, SavitzkyGolay
from rotor_monitor.dsp.orbit import demodulate_1x, Ellipse1X, orbit_stats, OrbitStats
from rotor_monitor.dsp.regime import (analytic_check, AnalyticCheck, classify,
                                      RegimeEstimate, RegimeThresholds)
from rotor_monitor.dsp.runout import RunoutStatus, SlowRollCompensator
from rotor_monitor.dsp.spectrum import (full_spectrum, FullSpectrum, FullSpectrumAnalyzer,
                                        FullSpectrumCascade)
from rotor_monitor.dsp.windows import (make_window, SampleWindow, SlidingWindows,
                                       WINDOW_NAMES, WindowSpec)

__all__ = [
    'AnalyzerConfig', 'AnalyticCheck', 'Ellipse1X', 'FullSpectrum', 'FullSpectrumAnalyzer',
    'FullSpectrumCascade', 'Kinematics', 'KinematicsEstimator', 'OrbitStats', 'ProbePair',
    'RegimeEstimate', 'RegimeThresholds', 'RunoutStatus', 'SampleWindow', 'SavitzkyGolay',
    'SlidingWindows', 'SlowRollCompensator', 'SpectrumLines', 'WINDOW_NAMES',
    'WindowAnalyzer', 'WindowResult', 'WindowSpec', 'analytic_check', 'classify',
    'demodulate_1x', 'full_spectrum', 'make_window', 'orbit_stats',
]
