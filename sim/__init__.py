"""multigrasp.sim."""
