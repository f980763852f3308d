"""multigrasp.client.robots."""
