# multigrasp: the grasp-planning service as a CPU-only container (DESIGN §15, docs/deploy.md).
#
#   make docker        # builds multigrasp:latest, here or on a machine that can pull
#   docker run -p 8080:8080 -v multigrasp-data:/data multigrasp:latest
#
# BuildKit (DOCKER_BUILDKIT=1) with the engine's built-in Dockerfile frontend: no `# syntax=`
# line, since that would pull a frontend image. Build inputs that must not end up in a layer come
# as secrets: `cacert` (a CA bundle for pip behind a TLS-inspecting proxy) and `pipconf` (a pip
# configuration file: index URLs, timeouts). Both are optional.
ARG BASE=python:3.11-slim

# ----------------------------------------------------------------------------------- build
# A virtualenv with every runtime wheel; only /opt/venv leaves this stage.
FROM ${BASE} AS build
ARG TORCH_VERSION=2.13.0
# Where torch's CPU build comes from when docker/wheels holds no torch wheel.
ARG TORCH_INDEX=https://download.pytorch.org/whl/cpu
ARG EXTRAS="server postgres"
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_WARN_SCRIPT_LOCATION=1 PYTHONDONTWRITEBYTECODE=1
RUN python3 -m venv /opt/venv

# Dependencies first, sources later: editing the code does not reinstall 1 GB of wheels; torch
# alone first, so a change of the other requirements does not reinstall it either.
COPY docker/wheels/ /wheels/
RUN --mount=type=secret,id=pipconf --mount=type=secret,id=cacert \
    --mount=type=cache,target=/root/.cache/pip \
    set -eu; \
    if [ -s /run/secrets/pipconf ]; then export PIP_CONFIG_FILE=/run/secrets/pipconf; fi; \
    if [ -s /run/secrets/cacert ]; then export PIP_CERT=/run/secrets/cacert; fi; \
    if ls /wheels/torch-"$TORCH_VERSION"+cpu-*.whl >/dev/null 2>&1; then \
        /opt/venv/bin/pip install --find-links /wheels "torch==$TORCH_VERSION+cpu"; \
    else \
        /opt/venv/bin/pip install --index-url "$TORCH_INDEX" "torch==$TORCH_VERSION+cpu"; \
    fi
COPY pyproject.toml docker/requirements.py /src/
RUN --mount=type=secret,id=pipconf --mount=type=secret,id=cacert \
    --mount=type=cache,target=/root/.cache/pip \
    set -eu; \
    if [ -s /run/secrets/pipconf ]; then export PIP_CONFIG_FILE=/run/secrets/pipconf; fi; \
    if [ -s /run/secrets/cacert ]; then export PIP_CERT=/run/secrets/cacert; fi; \
    pip=/opt/venv/bin/pip; \
    $pip install --no-deps "$(python3 /src/requirements.py /src/pyproject.toml --open3d)"; \
    python3 /src/requirements.py /src/pyproject.toml $EXTRAS > /tmp/requirements.txt; \
    $pip install -r /tmp/requirements.txt; \
    # Build-time only: C++ headers and CMake files of torch, pip itself, the test suites.
    site=$(/opt/venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])'); \
    rm -rf "$site"/torch/include "$site"/torch/share/cmake "$site"/torch/bin/test_* \
           "$site"/torch/test "$site"/caffe2 \
           "$site"/scipy/*/tests "$site"/scipy/*/*/tests "$site"/numpy/*/tests "$site"/numpy/tests; \
    find "$site" -name __pycache__ -prune -exec rm -rf {} +

COPY README.md /src/
COPY multigrasp /src/multigrasp
COPY hands /src/hands
COPY models /src/models
COPY planning /src/planning
COPY service /src/service
COPY client /src/client
COPY sim /src/sim
COPY examples /src/examples
COPY viewer /src/viewer
RUN --mount=type=secret,id=pipconf --mount=type=secret,id=cacert \
    --mount=type=cache,target=/root/.cache/pip \
    set -eu; \
    if [ -s /run/secrets/pipconf ]; then export PIP_CONFIG_FILE=/run/secrets/pipconf; fi; \
    if [ -s /run/secrets/cacert ]; then export PIP_CERT=/run/secrets/cacert; fi; \
    /opt/venv/bin/pip install --no-deps /src; \
    rm -rf /opt/venv/lib/python3*/site-packages/pip /opt/venv/lib/python3*/site-packages/setuptools

# --------------------------------------------------------------------------------- runtime
FROM ${BASE} AS runtime
# tini is PID 1: it forwards SIGTERM to the server and reaps children, so `docker stop` drains
# the in-flight plans and exits. Open3D's wheel links libusb, libgomp and libGL/libEGL, which a
# slim image lacks. libGL and libEGL are only loaded, never used (nothing renders), so their
# Mesa drivers (libglx-mesa0, libegl-mesa0: LLVM, Z3, ICU, ~200 MB) are replaced by empty
# packages of the same names, built here with dpkg-deb; dpkg's state stays consistent.
RUN set -eu; \
    pkgs="tini libusb-1.0-0 libgomp1 libgl1 libegl1"; \
    if ! dpkg -s $pkgs >/dev/null 2>&1; then \
        apt-get update; \
        for p in libglx-mesa0 libegl-mesa0; do \
            mkdir -p /tmp/$p/DEBIAN; \
            printf 'Package: %s\nVersion: 99:0-nodriver\nArchitecture: all\nMaintainer: multigrasp\nDescription: no GL driver: multigrasp never renders\n' "$p" \
                > /tmp/$p/DEBIAN/control; \
            dpkg-deb --build /tmp/$p /tmp/$p.deb >/dev/null; dpkg -i /tmp/$p.deb; \
        done; \
        DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $pkgs; \
        apt-get clean; rm -rf /var/lib/apt/lists/* /var/cache/apt/* /tmp/lib*; \
    fi; \
    # --no-log-init: no sparse lastlog/faillog entry for uid 10001 (MBs in a layer).
    useradd --no-log-init --system --uid 10001 --user-group --home-dir /data --no-create-home \
        --shell /usr/sbin/nologin multigrasp; \
    mkdir -p /data; chown multigrasp:multigrasp /data

COPY --from=build /opt/venv /opt/venv
# Fail the build, not the first start, when a shared library is missing. The import also
# compiles the representation's numba kernels into their cache (owned by the server's user:
# numba uses a cache directory only where it can write).
ENV NUMBA_CACHE_DIR=/opt/numba-cache
RUN PYTHONDONTWRITEBYTECODE=1 /opt/venv/bin/python -c \
    "import open3d, torch, fcl, scipy, sqlalchemy, psycopg, multigrasp.service.app, \
    multigrasp.models.representation.kernels"; \
    chown -R multigrasp:multigrasp /opt/numba-cache
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    MULTIGRASP_HOST=0.0.0.0 \
    MULTIGRASP_PORT=8080 \
    MULTIGRASP_WORKERS=1 \
    MULTIGRASP_DATA_DIR=/data \
    MULTIGRASP_LOG_FORMAT=json
# One worker: tracks (/v1/tracks) live in the process that created them.
USER multigrasp
WORKDIR /data
VOLUME ["/data"]
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=5s --start-period=120s --retries=3 \
    CMD ["multigrasp", "healthcheck"]
ENTRYPOINT ["tini", "-g", "--"]
CMD ["multigrasp", "serve"]
