"""
The ROS 2 side shared by both nodes: parameters, process life cycle, QoS.

Also the background node that the demo's listener and the bag recorder spin.

With ``sim/node.py`` and ``detector/node.py`` these are the only modules that import
rclpy; everything else in rotor_monitor runs without ROS.
"""
