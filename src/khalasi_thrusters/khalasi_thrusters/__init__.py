"""khalasi_thrusters."""
