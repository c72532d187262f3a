"""Test-wide settings: DDS stays on loopback, each test session has its own domain."""

import os

# Set before rclpy is imported anywhere: DDS must never leave loopback, and a
# test-specific domain keeps parallel runs (and other ROS users) apart.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.pop('ROS_STATIC_PEERS', None)


import pytest  # noqa: E402

from rotor_monitor.processes import reserve_domain_id  # noqa: E402


@pytest.fixture
def ros_domain_id():
    """Reserve a DDS domain id for one process-level test (see reserve_domain_id)."""
    with reserve_domain_id() as domain_id:
        yield domain_id
