"""
The ROS 2 side shared by both nodes: parameters, process life cycle, QoS.

With ``sim/node.py`` and ``detector/node.py`` these are the only modules that import
rclpy; everything else in rotor_monitor runs without ROS.
"""
