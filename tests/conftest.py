"""Shared pytest fixtures: ROS isolation (see khalasi_msgs_py.testing)."""
from khalasi_msgs_py.testing import ros_env, ros_session  # noqa: F401 - fixtures, found by pytest by name

import os

# Strict mode is the default in tests: an unexpected exception in a node callback stops the node with a
# named failure (exit 3) instead of being logged while the test waits (khalasi_msgs_py.node_utils.guarded).
os.environ.setdefault("KHALASI_STRICT", "1")
