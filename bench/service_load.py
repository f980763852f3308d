"""Load on the HTTP service: 1, 4 and 16 concurrent clients on a 300k-point scene.

The server runs as a subprocess (`multigrasp serve`) on 127.0.0.1 with a fresh data folder;
clients are threads of this process using the SDK (points as base64 float32, retries off so
every 429/503 is counted). Per level: throughput, p50/p99 latency, errors, 429/503 answers, the
server's peak RSS; then trials posted concurrently, counted back from the store.
Usage: python bench/service_load.py [--duration 30] [--clients 1 4 16] [--trials 400]
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import full_resolution, table, write_section  # noqa: E402

from multigrasp.client import ApiError, GraspClient, MultigraspClientError, RetryPolicy  # noqa: E402
from multigrasp.sim.scenes import make_scene  # noqa: E402
from multigrasp.trials import TrialStore  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rss_mb(pid: int) -> float:
    """Peak RSS (VmHWM) of a process, MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def start_server(data_dir: str, port: int, pool: int, queue: int) -> subprocess.Popen:
    env = {
        **os.environ,
        "MULTIGRASP_DATA_DIR": data_dir,
        "MULTIGRASP_POOL_SIZE": str(pool),
        "MULTIGRASP_QUEUE_SIZE": str(queue),
        "MULTIGRASP_LOG_LEVEL": "warning",
    }
    exe = Path(sys.executable).with_name("multigrasp")
    proc = subprocess.Popen([str(exe), "serve", "--port", str(port)], env=env)
    with GraspClient(f"http://127.0.0.1:{port}", retry=RetryPolicy(retries=0)) as c:
        deadline = time.monotonic() + 120
        while True:
            try:
                c.ready()
                return proc
            except MultigraspClientError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    proc.kill()
                    raise RuntimeError("server did not start") from None
                time.sleep(0.2)


def load_level(url: str, points: np.ndarray, clients: int, duration: float) -> dict:
    lat: list[float] = []
    errors, busy = 0, 0
    lock = threading.Lock()
    stop = time.monotonic() + duration

    def worker(k: int) -> None:
        nonlocal errors, busy
        with GraspClient(url, retry=RetryPolicy(retries=0), timeout=120) as c:
            while time.monotonic() < stop:
                t0 = time.perf_counter()
                try:
                    c.plan(points, top_k=10, seed=k)
                    with lock:
                        lat.append(time.perf_counter() - t0)
                except ApiError as e:
                    with lock:
                        busy += e.status in (429, 503)
                        errors += e.status not in (429, 503)
                    if e.status in (429, 503):
                        time.sleep(0.05)
                except MultigraspClientError:
                    with lock:
                        errors += 1

    t0 = time.perf_counter()
    with ThreadPoolExecutor(clients) as ex:
        list(ex.map(worker, range(clients)))
    wall = time.perf_counter() - t0
    ms = np.asarray(lat) * 1000 if lat else np.asarray([np.nan])
    return {
        "ok": len(lat),
        "rps": len(lat) / wall,
        "p50": float(np.percentile(ms, 50)),
        "p99": float(np.percentile(ms, 99)),
        "errors": errors,
        "busy": busy,
    }


def post_trials(url: str, grasp, n: int, clients: int) -> tuple[int, int]:
    """(acknowledged, failed) of n trial posts from `clients` threads."""
    ok = failed = 0
    lock = threading.Lock()

    def post(i: int) -> None:
        nonlocal ok, failed
        with GraspClient(url) as c:
            try:
                c.record_trial(grasp, success=bool(i % 2), source="sim", trial_id=f"bench-{i}")
                with lock:
                    ok += 1
            except MultigraspClientError:
                with lock:
                    failed += 1

    with ThreadPoolExecutor(clients) as ex:
        list(ex.map(post, range(n)))
    return ok, failed


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=30.0, help="seconds per load level")
    ap.add_argument("--clients", type=int, nargs="+", default=[1, 4, 16])
    ap.add_argument("--pool", type=int, default=max(1, min(4, os.cpu_count() or 1)))
    ap.add_argument("--queue", type=int, default=None, help="default: the service's (= pool)")
    ap.add_argument("--trials", type=int, default=400)
    args = ap.parse_args()
    points = full_resolution(make_scene(seed=100, num_objects=5))
    points = points.render(np.random.default_rng(0)).points
    data_dir = tempfile.mkdtemp(prefix="multigrasp-bench-")
    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    if args.queue is None:
        args.queue = args.pool
    proc = start_server(data_dir, port, args.pool, args.queue)
    rows = []
    try:
        with GraspClient(url) as c:
            warm = c.plan(points, top_k=10)  # warm-up: thread pools, caches
        for n in args.clients:
            r = load_level(url, points, n, args.duration)
            rows.append(
                [
                    n,
                    r["ok"],
                    r["rps"],
                    r["p50"],
                    r["p99"],
                    r["errors"],
                    r["busy"],
                    _rss_mb(proc.pid),
                ]
            )
            print(rows[-1], flush=True)
        grasp = warm[0] if len(warm) else None
        if grasp is None:
            raise RuntimeError("the warm-up plan returned no grasp to post trials for")
        acked, failed = post_trials(url, grasp, args.trials, 16)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
    with TrialStore(Path(data_dir) / "trials.sqlite") as store:
        stored = store.count()
    header = [
        "clients",
        "plans",
        "plans/s",
        "p50 ms",
        "p99 ms",
        "errors",
        "429/503",
        "server RSS MiB",
    ]
    body = table(header, rows)
    body += (
        f"\n\n{len(points)} points per request (base64 float32), top_k 10, other options "
        f"default; server pool {args.pool} threads + queue {args.queue}, {args.duration:.0f} s "
        f"per level; clients do not retry, so 429/503 are counted as answered. Server RSS is "
        f"its peak so far (VmHWM).\n\nTrials: {args.trials} posted by 16 threads, {acked} "
        f"acknowledged, {failed} failed, {stored} in the store after shutdown "
        f"({'none lost' if stored == acked else 'LOST ' + str(acked - stored)})."
    )
    write_section("service_load", body)


if __name__ == "__main__":
    main()
