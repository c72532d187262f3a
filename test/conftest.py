"""Test-wide settings: DDS stays on loopback, each test session has its own domain."""

import os

# Set before rclpy is imported anywhere: DDS must never leave loopback, and a
# test-specific domain keeps parallel runs (and other ROS users) apart.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.pop('ROS_STATIC_PEERS', None)
