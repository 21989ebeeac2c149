"""khalasi_policy."""
