"""
Pytest configuration shared by every test of the package.

Before anything imports rclpy it confines ROS 2 discovery to this machine
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) and gives the test run a
``ROS_DOMAIN_ID`` of its own (from the process id, in 10..99, unless the
environment already sets one), so that concurrent runs do not see each other.
"""

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if not os.environ.get('ROS_DOMAIN_ID'):
    os.environ['ROS_DOMAIN_ID'] = str(10 + os.getpid() % 90)

import pytest  # noqa: E402 - the environment must be set before ROS is imported


@pytest.fixture
def ros_context():
    """Yield an initialised ``rclpy.context.Context`` of this test; shut it down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
