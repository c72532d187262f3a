"""
The simulated proximity-probe driver.

:mod:`~rotor_monitor.sim.params` (configuration), :mod:`~rotor_monitor.sim.speed`
(speed profile), :mod:`~rotor_monitor.sim.probes` (probe model),
:mod:`~rotor_monitor.sim.truth` (the model's ground truth), :mod:`~rotor_monitor.sim.core`
(:class:`SimCore`, no ROS) and :mod:`~rotor_monitor.sim.node` (the ROS node).
"""
