"""`make docker-test`: the image builds, runs healthy as a non-root user, plans the shipped
sample cloud, keeps a trial on its volume across `docker restart`, and stops cleanly.

Marker ``docker`` (out of the default run): needs a Docker daemon and skips cleanly without
one. It builds through ``docker/build.sh`` (cached layers make a rebuild quick).
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import time
import urllib.error
import urllib.request
import uuid
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.docker

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "tests" / "data" / "sample_cloud.npy"
IMAGE = os.environ.get("IMAGE", "multigrasp:latest")
DOCKER = "/usr/bin/docker" if os.path.exists("/usr/bin/docker") else (shutil.which("docker") or "")


def docker(*args: str, check: bool = True, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [DOCKER, *args], capture_output=True, text=True, check=check, timeout=timeout
    )


@pytest.fixture(scope="module")
def image():
    if not DOCKER:
        pytest.skip("no docker client")
    try:
        docker("info", timeout=20)
    except (subprocess.SubprocessError, OSError) as exc:
        pytest.skip(f"no Docker daemon: {exc}")
    if os.environ.get("MULTIGRASP_DOCKER_SKIP_BUILD") != "1":
        subprocess.run([str(ROOT / "docker" / "build.sh")], check=True, cwd=ROOT, timeout=3600)
    return IMAGE


def _get(url: str, timeout: float = 5) -> tuple[int, dict]:
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"{}")


def _post(url: str, body: dict, timeout: float = 120) -> tuple[int, dict]:
    req = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"{}")


def _wait_healthy(name: str, timeout_s: float = 240) -> None:
    deadline = time.monotonic() + timeout_s
    status = ""
    while time.monotonic() < deadline:
        status = docker("inspect", "-f", "{{.State.Health.Status}}", name).stdout.strip()
        if status == "healthy":
            return
        if docker("inspect", "-f", "{{.State.Running}}", name).stdout.strip() != "true":
            break
        time.sleep(1)
    logs = docker("logs", "--tail", "50", name, check=False)
    raise AssertionError(f"container {status or 'not running'}: {logs.stdout}{logs.stderr}")


def _port(name: str) -> int:
    out = docker("port", name, "8080/tcp").stdout.splitlines()[0]
    return int(out.rsplit(":", 1)[1])


def test_image_runs_plans_keeps_trials_and_stops_cleanly(image):
    name = f"mg-test-{uuid.uuid4().hex[:8]}"
    volume = f"{name}-data"
    docker(
        "run", "-d", "--name", name, "-p", "127.0.0.1::8080", "-v", f"{volume}:/data",
        "--health-interval", "2s", image,
    )
    try:
        _wait_healthy(name)
        assert docker("exec", name, "id", "-u").stdout.strip() not in ("", "0")
        url = f"http://127.0.0.1:{_port(name)}"
        assert _get(f"{url}/readyz")[0] == 200

        cloud = np.load(SAMPLE)
        b64 = base64.b64encode(np.ascontiguousarray(cloud, "<f4").tobytes()).decode()
        status, plan = _post(f"{url}/v1/grasps", {"cloud": {"points_b64": b64}, "top_k": 3})
        assert status == 200 and plan["grasps"], plan
        g = plan["grasps"][0]
        trial = {
            "trial_id": f"{name}-t1",
            "hand": plan["hand"],
            "representation": g["representation"],
            "angle_index": g["angle_index"],
            "depth_index": g["depth_index"],
            "grasp_type_index": g["grasp_type_index"],
            "success": True,
            "request_id": plan["request_id"],
        }
        assert _post(f"{url}/v1/trials", trial)[0] == 201

        docker("restart", name, timeout=60)
        _wait_healthy(name)
        url = f"http://127.0.0.1:{_port(name)}"  # the host port may change on restart
        status, stored = _get(f"{url}/v1/trials/{name}-t1")
        assert status == 200 and stored["request_id"] == plan["request_id"]

        t0 = time.monotonic()
        docker("stop", name, timeout=60)  # SIGTERM, SIGKILL after docker's 10 s
        took = time.monotonic() - t0
        state = json.loads(docker("inspect", "-f", "{{json .State}}", name).stdout)
        # 143 = terminated by the SIGTERM that uvicorn re-raises after its clean shutdown;
        # 137 would be docker's SIGKILL after the 10 s grace period.
        assert took < 10 and state["ExitCode"] in (0, 143), (took, state)
        assert not state["OOMKilled"]
        assert "Application shutdown complete" in docker("logs", name).stderr
    finally:
        docker("rm", "-f", name, check=False)
        docker("volume", "rm", "-f", volume, check=False)


def _compose() -> list[str] | None:
    if shutil.which("docker-compose"):
        return ["docker-compose"]
    if subprocess.run([DOCKER, "compose", "version"], capture_output=True).returncode == 0:
        return [DOCKER, "compose"]
    return None


def test_compose_with_postgres_stores_trials_in_postgres(image):
    """docker/compose.yaml --profile postgres: a trial posted to the service lands in the
    PostgreSQL container's table."""
    compose = _compose()
    if compose is None:
        pytest.skip("neither docker-compose nor docker compose")
    from multigrasp.service.process import free_port

    project = f"mgtest{uuid.uuid4().hex[:6]}"
    port = free_port()
    pg_image = "multigrasp-postgres:15"
    if docker("image", "inspect", pg_image, check=False).returncode != 0:
        pg_image = "postgres:15"
    env = {
        **os.environ,
        "POSTGRES_PASSWORD": "compose-test",
        "MULTIGRASP_DATABASE_URL": "postgresql://multigrasp:compose-test@postgres:5432/multigrasp",
        "MULTIGRASP_POSTGRES_IMAGE": pg_image,
        "MULTIGRASP_PUBLISH": f"127.0.0.1:{port}",
        "MULTIGRASP_IMAGE": image,
    }
    base = [*compose, "-p", project, "-f", str(ROOT / "docker" / "compose.yaml")]
    base += ["--profile", "postgres"]
    subprocess.run([*base, "up", "-d"], env=env, check=True, timeout=300, capture_output=True)
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            try:
                if _get(f"{url}/readyz")[0] == 200:
                    break
            except (urllib.error.URLError, OSError, json.JSONDecodeError):
                pass
            time.sleep(2)
        body = {
            "trial_id": f"{project}-1",
            "hand": "inspire",
            "representation": [[[0.5, 0.5]] * 5] * 12,
            "angle_index": 1,
            "depth_index": 1,
            "grasp_type_index": 1,
            "success": True,
        }
        assert _post(f"{url}/v1/trials", body)[0] == 201
        pg = f"{project}_postgres_1"
        if docker("inspect", pg, check=False).returncode != 0:
            pg = f"{project}-postgres-1"  # Compose v2 names
        sql = "SELECT trial_id FROM trials"
        out = docker("exec", pg, "psql", "-U", "multigrasp", "-d", "multigrasp", "-tAc", sql)
        assert out.stdout.split() == [f"{project}-1"]
    finally:
        subprocess.run([*base, "down", "-v"], env=env, timeout=120, capture_output=True)
