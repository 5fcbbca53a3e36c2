"""Shared fixtures. ROS tests get their own DDS domain and rclpy context, on localhost only."""

import os

import pytest

# Read by the rmw layer at rclpy.init. Without it Fast DDS announces itself by multicast on every
# interface; LOCALHOST keeps discovery and data on 127.0.0.1. Child processes inherit it.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """A DDS domain id in 1..232 from the pid, so parallel test runs do not see each other."""
    return 1 + os.getpid() % 232
