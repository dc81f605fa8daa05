"""Modal identification and SHM analysis of measured displacements."""
