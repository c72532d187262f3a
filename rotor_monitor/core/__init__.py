"""ROS-free scientific core: model parameters, analytic results, Filippov integrator."""

from rotor_monitor.core.params import MachineScale, RotorParams

__all__ = ['MachineScale', 'RotorParams']
