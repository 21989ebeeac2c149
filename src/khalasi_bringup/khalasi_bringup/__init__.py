"""khalasi_bringup."""
