"""multigrasp.service: the HTTP layer (FastAPI app, schemas, worker pool, settings)."""
