"""multigrasp.hands."""
