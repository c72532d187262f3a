"""Test-wide settings (DDS on loopback, a domain per session) and shared fixtures."""

import os
import sys

# Set before rclpy is imported anywhere: DDS must never leave loopback, and a
# test-specific domain keeps parallel runs (and other ROS users) apart.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ.pop('ROS_STATIC_PEERS', None)
# The venv is an install prefix (scripts/setup-venv installs the package into it): the
# ament index must find rotor_monitor there, as `ros2 run` would after sourcing it.
_prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
if sys.prefix not in _prefixes:
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([sys.prefix] + _prefixes)


import pytest  # noqa: E402

from support.domains import reserve_domain_id  # noqa: E402, I100 - the tests' helpers


@pytest.fixture
def ctx():
    """Provide a private rclpy context (and executor) per test."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    yield context, executor
    executor.shutdown()
    context.try_shutdown()


@pytest.fixture
def ros_domain_id():
    """Reserve a DDS domain id for one process-level test (see reserve_domain_id)."""
    with reserve_domain_id() as domain_id:
        yield domain_id


@pytest.fixture
def rig(tmp_path):
    """Yield sim/detector processes and a /diagnostics listener in a reserved domain."""
    from support.rig import Rig
    with reserve_domain_id() as domain_id:
        processes = Rig(domain_id, tmp_path)
        try:
            yield processes
        finally:
            processes.close()
