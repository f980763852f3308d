"""Soak: mixed plan and trial traffic at a fixed rate against a `multigrasp serve` it starts.

Open loop: requests are issued on a fixed schedule (``--plan-rate`` plans/s of the shipped
sample cloud, tests/data/sample_cloud.npy, 8000 points, and ``--trial-rate`` trial posts/s, with
every 10th trial a retry of an earlier trial_id), each on its own worker thread, so a slow
answer does not slow the offered load. Reports per kind: requests, p50/p99 latency, errors
(transport failures and any status but 200/201, 503 pool-full counted apart); the server's RSS
sampled every 5 s: after the first minute (warm-up), at the end, its growth and its slope over
the run after warm-up; and finally that every acknowledged trial is in the store.
Usage: python bench/soak.py [--minutes 30] [--plan-rate 0.5] [--trial-rate 2] [--write]
"""

from __future__ import annotations

import argparse
import base64
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import table, write_section  # noqa: E402

from multigrasp.service.process import ServerProcess  # noqa: E402
from multigrasp.trials import open_store  # noqa: E402

SAMPLE = ROOT / "tests" / "data" / "sample_cloud.npy"


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


class Recorder:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.lat: dict[str, list[float]] = {"plan": [], "trial": []}
        self.errors = {"plan": 0, "trial": 0}
        self.busy = {"plan": 0, "trial": 0}
        self.acked: set[str] = set()

    def add(self, kind: str, seconds: float, status: int | None, trial_id: str | None = None):
        with self.lock:
            if status in (200, 201):
                self.lat[kind].append(seconds)
                if trial_id is not None:
                    self.acked.add(trial_id)
            elif status == 503:
                self.busy[kind] += 1
            else:
                self.errors[kind] += 1


def trial_body(i: int, rep: list) -> dict:
    return {
        "trial_id": f"soak-{i:07d}",
        "hand": "inspire",
        "representation": rep,
        "angle_index": i % 12,
        "depth_index": i % 5,
        "grasp_type_index": i % 4,
        "success": bool(i % 2),
        "source": "real",
        "metadata": {"soak": i},
    }


def run(minutes: float, plan_rate: float, trial_rate: float) -> dict:
    cloud = np.load(SAMPLE)
    b64 = base64.b64encode(np.ascontiguousarray(cloud, "<f4").tobytes()).decode()
    plan_body = {"cloud": {"points_b64": b64}, "top_k": 5}
    rep = np.random.default_rng(0).uniform(0, 1, (12, 5, 2)).round(4).tolist()
    rec = Recorder()
    duration = minutes * 60.0
    with tempfile.TemporaryDirectory(prefix="mg-soak-") as tmp:
        env = {"MULTIGRASP_LOG_LEVEL": "warning", "MULTIGRASP_PRELOAD_HANDS": '["inspire"]'}
        srv = ServerProcess(Path(tmp) / "data", env=env).start()
        client = httpx.Client(base_url=srv.url, timeout=60, limits=httpx.Limits(max_connections=64))
        samples: list[tuple[float, float]] = []
        done = threading.Event()

        def sample_rss():
            t0 = time.monotonic()
            while not done.is_set():
                samples.append((time.monotonic() - t0, rss_mb(srv.proc.pid)))
                done.wait(5.0)

        def plan():
            t = time.perf_counter()
            try:
                status = client.post("/v1/grasps", json=plan_body).status_code
            except httpx.HTTPError:
                status = None
            rec.add("plan", time.perf_counter() - t, status)

        def post(i: int):
            body = trial_body(i - 5 if i % 10 == 9 and i > 5 else i, rep)  # some retries
            t = time.perf_counter()
            try:
                status = client.post("/v1/trials", json=body).status_code
            except httpx.HTTPError:
                status = None
            rec.add("trial", time.perf_counter() - t, status, body["trial_id"])

        sampler = threading.Thread(target=sample_rss, daemon=True)
        sampler.start()
        events = []  # (time, kind) on a fixed schedule
        events += [(k / plan_rate, "plan") for k in range(int(duration * plan_rate))]
        events += [(k / trial_rate, "trial") for k in range(int(duration * trial_rate))]
        events.sort()
        t_start = time.monotonic()
        n_trial = 0
        with ThreadPoolExecutor(max_workers=64) as pool:
            for at, kind in events:
                delay = t_start + at - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if kind == "plan":
                    pool.submit(plan)
                else:
                    pool.submit(post, n_trial)
                    n_trial += 1
        elapsed = time.monotonic() - t_start
        done.set()
        sampler.join()
        client.close()
        srv.stop()
        with open_store(Path(tmp) / "data" / "trials.sqlite") as store:
            stored = set(store.read().trial_id)
    warm = [r for t, r in samples if t >= min(60.0, duration / 3)]
    ts = np.array([t for t, _ in samples if t >= min(60.0, duration / 3)])
    slope = float(np.polyfit(ts / 60.0, warm, 1)[0]) if len(warm) >= 3 else float("nan")
    return {
        "rec": rec,
        "elapsed": elapsed,
        "rss_warm": warm[0] if warm else float("nan"),
        "rss_end": samples[-1][1] if samples else float("nan"),
        "rss_max": max(r for _, r in samples) if samples else float("nan"),
        "slope": slope,
        "lost": len(rec.acked - stored),
        "acked": len(rec.acked),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--plan-rate", type=float, default=0.5, help="plans per second")
    ap.add_argument("--trial-rate", type=float, default=2.0, help="trial posts per second")
    ap.add_argument("--write", action="store_true", help="write the bench/RESULTS.md section")
    args = ap.parse_args()
    r = run(args.minutes, args.plan_rate, args.trial_rate)
    rec = r["rec"]
    rows = []
    for kind in ("plan", "trial"):
        lat = np.array(rec.lat[kind]) * 1000
        n = len(lat) + rec.errors[kind] + rec.busy[kind]
        rows.append(
            [
                kind,
                n,
                f"{np.percentile(lat, 50):.0f}" if len(lat) else "-",
                f"{np.percentile(lat, 99):.0f}" if len(lat) else "-",
                rec.errors[kind],
                rec.busy[kind],
            ]
        )
    body = (
        f"{args.minutes:g} min at a fixed {args.plan_rate:g} plans/s (8000-point sample cloud) "
        f"+ {args.trial_rate:g} trial posts/s (every 10th a retried trial_id), one "
        f"`multigrasp serve` (default pool), SQLite store; ran {r['elapsed'] / 60:.1f} min. "
        "On a shared host other jobs inflate the latencies: read them with the load.\n\n"
        + table(["kind", "requests", "p50 ms", "p99 ms", "errors", "503 pool full"], rows)
        + "\n\n"
        + table(
            ["server RSS after warm-up MiB", "at the end MiB", "max MiB", "growth MiB",
             "slope after warm-up MiB/min"],
            [[
                f"{r['rss_warm']:.0f}",
                f"{r['rss_end']:.0f}",
                f"{r['rss_max']:.0f}",
                f"{r['rss_end'] - r['rss_warm']:+.0f}",
                f"{r['slope']:+.2f}",
            ]],
        )
        + f"\n\nAcknowledged trials: {r['acked']}; missing from the store afterwards: "
        f"{r['lost']}."
    )
    if args.write:
        write_section("Soak (bench/soak.py)", body)
    else:
        print(body)
    return 0 if r["lost"] == 0 and sum(rec.errors.values()) == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
