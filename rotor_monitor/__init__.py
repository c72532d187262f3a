"""
rotor_monitor: friction-induced backward whirl monitoring for rotating machinery.

The ROS-free core lives in :mod:`rotor_monitor.core` (model, Filippov integrator, analytic
formulas, steady-state classification, figures, command line) and the signal processing in
:mod:`rotor_monitor.dsp`.  The ROS 2 nodes (``sim_node``, ``detector_node``) are thin
wrappers around them and are the only modules that import rclpy.
"""

__version__ = '0.1.0'
