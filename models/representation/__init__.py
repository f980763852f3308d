"""multigrasp.models.representation."""
