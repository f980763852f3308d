"""multigrasp.models."""
