"""
rotor_monitor: friction-induced backward whirl monitoring for rotating machinery.

The ROS-free core lives in :mod:`rotor_monitor.core` (model, Filippov integrator, analytic
formulas, the machine in SI, steady-state classification, figures, command line), the
signal processing in :mod:`rotor_monitor.dsp`, the wire formats in
:mod:`rotor_monitor.interface` and the node parameters in :mod:`rotor_monitor.params`.
:mod:`rotor_monitor.sim` and :mod:`rotor_monitor.detector` each hold a ROS-free core and a
thin node; those two ``node.py`` and :mod:`rotor_monitor.ros` are the only modules that
import rclpy.  The model: docs/model.md.
"""

__version__ = '0.1.0'

import logging as _logging

# A library leaves the handlers to its application (the logging HOWTO): the nodes and the
# command lines report what the package logs through their own channels (e.g. the
# detector's ROS logger prints the Rerun sink's start-up warnings), and without this
# handler Python's last-resort handler would print every warning a second time.
_logging.getLogger(__name__).addHandler(_logging.NullHandler())
