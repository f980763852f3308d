#!/bin/sh
# `make docker`: build the service image (and the PostgreSQL stand-in where needed).
#
# Works unchanged where registries can be pulled from; on a machine that reaches Debian's and
# Python's package registries but no container registry it falls back by itself:
#   - BASE (python:3.11-slim) cannot be pulled -> a Debian base made by docker/base.sh;
#   - a CPU torch wheel lies in a folder PIP_FIND_LINKS (or pip's find-links) names -> it is
#     copied into docker/wheels/ (git-ignored) and installed from there, not from PyTorch's index;
#   - the host's CA bundle and pip configuration reach pip as BuildKit secrets, never a layer.
# Env: DOCKER, IMAGE, BASE, LOCAL_BASE, TORCH_VERSION, POSTGRES_IMAGE, CACERT.
set -eu
cd "$(dirname "$0")/.."
DOCKER=${DOCKER:-$( [ -x /usr/bin/docker ] && echo /usr/bin/docker || echo docker )}
IMAGE=${IMAGE:-multigrasp:latest}
BASE=${BASE:-python:3.11-slim}
. /etc/os-release
LOCAL_BASE=${LOCAL_BASE:-multigrasp-base:${VERSION_CODENAME:-bookworm}}
TORCH_VERSION=${TORCH_VERSION:-2.13.0}
POSTGRES_IMAGE=${POSTGRES_IMAGE:-postgres:15}
PY=${PY:-python3}
mkdir -p build/docker docker/wheels

have_image() { "$DOCKER" image inspect "$1" >/dev/null 2>&1; }
pullable() { have_image "$1" || "$DOCKER" pull -q "$1" >/dev/null 2>&1; }

# --- base image
if pullable "$BASE"; then
  base=$BASE
else
  echo "docker: cannot pull $BASE; using the local Debian base $LOCAL_BASE" >&2
  have_image "$LOCAL_BASE" || docker/base.sh "$LOCAL_BASE" "$DOCKER"
  base=$LOCAL_BASE
fi

# --- a local CPU torch wheel (copied only when it changed: the COPY layer stays cached)
links="${PIP_FIND_LINKS:-} $("$PY" -m pip config get global.find-links 2>/dev/null || true)"
for dir in $links; do
  dir=${dir#file://}
  for whl in "$dir"/torch-"$TORCH_VERSION"+cpu-*.whl; do
    [ -f "$whl" ] || continue
    cmp -s "$whl" "docker/wheels/$(basename "$whl")" || cp "$whl" docker/wheels/
  done
done

# --- pip settings for the build: the host's index URLs (http/https only: file:// folders do not
# exist inside the build) and timeouts, as a pip.conf passed as a secret.
"$PY" - > build/docker/pip.conf <<'PYEOF'
import os, subprocess, sys
conf = {}
out = subprocess.run([sys.executable, "-m", "pip", "config", "list"], capture_output=True,
                     text=True).stdout
for line in out.splitlines():
    key, _, value = line.partition("=")
    conf[key.split(".", 1)[-1]] = value.strip().strip("'\"")
for key in ("index-url", "extra-index-url", "timeout", "default-timeout", "retries",
            "trusted-host"):
    env = os.environ.get("PIP_" + key.upper().replace("-", "_"))
    if env:
        conf[key] = env
print("[global]")
for key in ("index-url", "extra-index-url", "timeout", "default-timeout", "retries",
            "trusted-host"):
    if key in conf:
        urls = [u for u in conf[key].split() if not u.startswith("file:")]
        if urls:
            print(f"{key} = {' '.join(urls)}")
PYEOF

CACERT=${CACERT:-${PIP_CERT:-/etc/ssl/certs/ca-certificates.crt}}
secrets="--secret id=pipconf,src=build/docker/pip.conf"
[ -f "$CACERT" ] && secrets="$secrets --secret id=cacert,src=$CACERT"

# shellcheck disable=SC2086
DOCKER_BUILDKIT=1 "$DOCKER" build -f docker/Dockerfile --build-arg "BASE=$base" \
  --build-arg "TORCH_VERSION=$TORCH_VERSION" $secrets -t "$IMAGE" .

# --- PostgreSQL for the compose profile: the official image, or a stand-in on the same base.
if ! pullable "$POSTGRES_IMAGE"; then
  echo "docker: cannot pull $POSTGRES_IMAGE; building the stand-in multigrasp-postgres:15" >&2
  DOCKER_BUILDKIT=1 "$DOCKER" build -f docker/postgres.Dockerfile --build-arg "BASE=$base" \
    -t multigrasp-postgres:15 docker
fi
echo "built $IMAGE on $base; $("$DOCKER" image inspect -f '{{.Size}}' "$IMAGE" | \
  awk '{printf "%.0f MB", $1/1e6}')"
