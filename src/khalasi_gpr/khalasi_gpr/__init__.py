"""khalasi_gpr."""
