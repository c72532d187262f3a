"""
The wire formats of rotor_monitor's topics.

* :mod:`~rotor_monitor.interface.probe_stream`: the ``probes`` layout, its decoder and
  checks, and the ``rotor_state`` decoder (no ROS imports);
* :mod:`~rotor_monitor.interface.spectrum`: ``full_spectrum`` (no ROS imports);
* :mod:`~rotor_monitor.interface.diagnostics`: levels, key/value text, statuses
  (no ROS imports);
* :mod:`~rotor_monitor.interface.messages`: the ROS messages built from them (the only
  module here that imports message packages).
"""
