"""
Recorded data: rosbag2 (MCAP) recordings of the probe stream, written and analysed offline.

* :mod:`rotor_monitor.bag.writer`: a rosbag2 directory (``DIR/DIR_0.mcap`` and
  ``metadata.yaml``) as ``ros2 bag record -s mcap`` of ROS 2 Jazzy writes it;
* :mod:`rotor_monitor.bag.sim_recording`: the sim's topics from the exact core, block by
  block, without DDS;
* :mod:`rotor_monitor.bag.reader`: streams decoded messages out of a bag (also a
  truncated one);
* :mod:`rotor_monitor.bag.analyze`: the detector's analysis of a bag, as fast as the
  machine allows, with the per-window report;
* :mod:`rotor_monitor.bag.recorder`: records live topics over DDS into a bag (the PyPI
  ROS wheels have no ``ros2 bag``);
* :mod:`rotor_monitor.bag.cli`: ``rotor-monitor record-sim`` and ``rotor-monitor analyze``.

MCAP is read and written with the ``mcap`` and ``mcap-ros2-support`` libraries, so no
ROS installation is needed to analyse a recording (writing serializes with rclpy, and the
recorder is an rclpy node).  Everything the package uses of the detector, the sim and the
stream codec is imported through :mod:`rotor_monitor.bag.project`.
"""
