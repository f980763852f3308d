# A stand-in for the official postgres image, for machines that cannot pull it: Debian's
# PostgreSQL on the same Debian base as the service, honouring the official image's
# POSTGRES_USER / POSTGRES_PASSWORD / POSTGRES_DB and its data directory. Built by `make docker`
# only where `postgres:15` cannot be pulled.
ARG BASE=multigrasp-base:bookworm
FROM ${BASE}
RUN set -eu; apt-get update; \
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends postgresql; \
    rm -rf /var/lib/apt/lists/*; \
    ver=$(ls /usr/lib/postgresql); ln -s /usr/lib/postgresql/$ver/bin /usr/lib/postgresql/bin; \
    mkdir -p /var/lib/postgresql/data /var/run/postgresql; \
    chown -R postgres:postgres /var/lib/postgresql /var/run/postgresql
COPY postgres-entrypoint.sh /usr/local/bin/postgres-entrypoint.sh
ENV PGDATA=/var/lib/postgresql/data PATH=/usr/lib/postgresql/bin:$PATH
USER postgres
VOLUME ["/var/lib/postgresql/data"]
EXPOSE 5432
STOPSIGNAL SIGINT
HEALTHCHECK --interval=5s --timeout=5s --retries=10 CMD ["pg_isready", "-h", "127.0.0.1"]
ENTRYPOINT ["tini", "--", "/usr/local/bin/postgres-entrypoint.sh"]
CMD ["postgres"]
