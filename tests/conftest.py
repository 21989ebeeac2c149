"""Shared pytest fixtures: ROS isolation (see khalasi_msgs_py.testing)."""
from khalasi_msgs_py.testing import ros_env, ros_session  # noqa: F401  (fixtures)
