# All set-up on a fresh machine happens here: `make serve` and `make test` install what they need.
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
STAMP := $(VENV)/.installed

.PHONY: install serve test test-all bench lint openapi clean docker docker-test

install: $(STAMP)

$(STAMP): pyproject.toml
	@# Open3D links against libusb; a bare Debian lacks it.
	@ldconfig -p | grep -q libusb-1.0 || { \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq libusb-1.0-0 libgomp1; \
	  else echo "install libusb-1.0-0 (apt-get install libusb-1.0-0)"; exit 1; fi; }
	python3 -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	@# The CPU build of torch; a looser requirement would pull a multi-GB CUDA build.
	$(PIP) install -q torch==2.13.0
	$(PIP) install -q -e '.[dev,server,client,sim,robots,postgres]'
	touch $(STAMP)

serve: install
	$(VENV)/bin/multigrasp serve

test: install
	$(PY) -m pytest -q

test-all: install
	$(PY) -m pytest -q -m ''

lint: install
	$(VENV)/bin/ruff check .

bench: install
	$(PY) bench/plan_latency.py
	$(PY) bench/collision.py
	$(PY) bench/service_load.py

openapi: install
	$(VENV)/bin/multigrasp openapi --out openapi.yaml

clean:
	rm -rf $(VENV) build *.egg-info

# The service image (docker/Dockerfile); falls back to a local Debian base where no registry can
# be pulled from (docker/build.sh, docs/deploy.md).
docker:
	docker/build.sh

# Build, run and check the image: healthy, non-root, a plan, a trial across a restart, a clean stop.
docker-test: install docker
	MULTIGRASP_DOCKER_SKIP_BUILD=1 $(PY) -m pytest -q -m docker tests/test_docker.py
