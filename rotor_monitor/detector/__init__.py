"""
The rub and backward-whirl detector.

:mod:`~rotor_monitor.detector.params` (configuration),
:mod:`~rotor_monitor.detector.stream_checks` (the stream's time base),
:mod:`~rotor_monitor.detector.faults` (input faults),
:mod:`~rotor_monitor.detector.report` (one record per analysis window),
:mod:`~rotor_monitor.detector.status` (levels and key/values),
:mod:`~rotor_monitor.detector.core` (:class:`DetectorCore`, no ROS) and
:mod:`~rotor_monitor.detector.node` (the ROS node).
"""
