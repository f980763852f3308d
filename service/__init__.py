"""multigrasp.service."""
