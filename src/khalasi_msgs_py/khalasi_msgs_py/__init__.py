"""khalasi_msgs_py."""
