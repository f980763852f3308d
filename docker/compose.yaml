# multigrasp with Docker Compose (v2 `docker compose` or Debian's docker-compose 1.29).
#
#   docker compose -f docker/compose.yaml up -d          # the service; trials in SQLite on /data
#
#   # plus PostgreSQL, the trial store a fleet of cells shares:
#   export POSTGRES_PASSWORD=change-me
#   export MULTIGRASP_DATABASE_URL=postgresql://multigrasp:change-me@postgres:5432/multigrasp
#   docker compose -f docker/compose.yaml --profile postgres up -d
#
# Settings come from the environment (or an .env file beside this one): MULTIGRASP_API_TOKEN
# (empty: no token), MULTIGRASP_PUBLISH (host address:port, default 127.0.0.1:8080),
# MULTIGRASP_IMAGE, MULTIGRASP_POSTGRES_IMAGE (default postgres:15; `make docker` builds
# multigrasp-postgres:15 where that cannot be pulled). See docs/deploy.md.
services:
  multigrasp:
    image: ${MULTIGRASP_IMAGE:-multigrasp:latest}
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "${MULTIGRASP_PUBLISH:-127.0.0.1:8080}:8080"
    environment:
      MULTIGRASP_API_TOKEN: ${MULTIGRASP_API_TOKEN:-}
      MULTIGRASP_DATABASE_URL: ${MULTIGRASP_DATABASE_URL:-}
      MULTIGRASP_LOG_LEVEL: ${MULTIGRASP_LOG_LEVEL:-info}
    volumes:
      - multigrasp-data:/data
    restart: unless-stopped
    # docker's default; the server drains in-flight plans within MULTIGRASP_SHUTDOWN_TIMEOUT_S (8 s)
    stop_grace_period: 10s

  postgres:
    profiles: ["postgres"]
    image: ${MULTIGRASP_POSTGRES_IMAGE:-postgres:15}
    environment:
      POSTGRES_USER: multigrasp
      POSTGRES_DB: multigrasp
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-}
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-h", "127.0.0.1", "-U", "multigrasp"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

volumes:
  multigrasp-data:
  postgres-data:
