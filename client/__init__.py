"""multigrasp.client."""
