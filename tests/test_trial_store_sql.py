"""The shared trial store (docs/design.md §12): PostgreSQL through SQLAlchemy behaves as SQLite
does (same rows, idempotent trial_id, conflicts), the service and `multigrasp train` use it from
a URL, and no acknowledged trial is lost when the server is killed mid-stream (both stores).

The PostgreSQL cases start a throwaway server (tests/pgserver.py) and skip where none can start.
"""

from __future__ import annotations

import json
import sqlite3
import threading

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from multigrasp.cli import main as cli_main
from multigrasp.models.decision import CARD_FILE
from multigrasp.models.train import hand_dims
from multigrasp.service.app import create_app
from multigrasp.service.process import ServerProcess
from multigrasp.service.settings import Settings
from multigrasp.trials import (
    SqlTrialStore,
    Trial,
    TrialConflictError,
    TrialStore,
    describe,
    open_store,
)

HAND = "inspire"
DIMS = hand_dims(HAND)
A, D = DIMS.num_angles, DIMS.num_depths


def trial(i: int, **kw) -> Trial:
    rng = np.random.default_rng(i)
    base = dict(
        hand=HAND,
        representation=rng.uniform(0, 1, (A, D, 2)).astype(np.float32),
        angle_index=i % A,
        depth_index=i % D,
        grasp_type_index=i % DIMS.num_types,
        success=bool(i % 2),
        source="sim",
        metadata={"i": i},
    )
    return Trial(**{**base, **kw})


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def target(request, tmp_path):
    """A fresh store's target: a SQLite path or a PostgreSQL URL."""
    if request.param == "sqlite":
        return str(tmp_path / "trials.sqlite")
    return request.getfixturevalue("postgres_url")


def test_open_store_picks_the_backend(tmp_path, target):
    with open_store(target) as store:
        kind = SqlTrialStore if target.startswith("postgresql://") else TrialStore
        assert isinstance(store, kind)
    with open_store(f"sqlite:///{tmp_path}/u.sqlite") as store:
        assert isinstance(store, TrialStore) and store.path == tmp_path / "u.sqlite"
    with pytest.raises(ValueError, match="unsupported"):
        open_store("mysql://h/db")
    assert describe("postgresql://u:secret@h/db") == "postgresql://u:***@h/db"


def test_same_rows_and_semantics(target):
    with open_store(target) as store:
        assert store.count() == 0 and len(store.read()) == 0
        ids = [store.insert(trial(i))[0] for i in range(7)]
        store.insert(trial(99, hand="parallel_jaw", grasp_type_index=0))
        assert store.count() == 8 and store.count(HAND) == 7
        assert store.hands() == ["inspire", "parallel_jaw"]
        t = store.read(HAND)
        assert list(t.trial_id) == ids
        assert t.features.shape == (7, A, D, 2) and t.features.dtype == np.float32
        np.testing.assert_array_equal(t.features[3], trial(3).representation)
        np.testing.assert_array_equal(t.success, np.arange(7) % 2 == 1)
        assert [len(b) for b in store.iter_batches(HAND, batch_size=3)] == [3, 3, 1]
        # idempotent trial_id; a different content under the same id is a conflict
        assert store.insert(trial(1, trial_id="abc")) == ("abc", True)
        assert store.insert(trial(1, trial_id="abc")) == ("abc", False)
        with pytest.raises(TrialConflictError):
            store.insert(trial(2, trial_id="abc"))
        got = store.get("abc")
        assert got.metadata == {"i": 1} and got.success is True
        np.testing.assert_array_equal(got.representation, trial(1).representation)
        assert store.get("nope") is None


def test_export_from_either_store(target, tmp_path):
    with open_store(target) as store:
        for i in range(3):
            store.insert(trial(i))
    out = tmp_path / "t.npz"
    assert cli_main(["trials", "export", "--db", target, "--out", str(out)]) == 0
    assert np.load(out)["features"].shape == (3, A, D, 2)


@pytest.mark.postgres
def test_concurrent_services_share_one_database(postgres_url):
    """Two stores (as two services) post the same retried ids at once: each stored once."""
    stores = [open_store(postgres_url) for _ in range(2)]

    def work(k: int):
        for i in range(20):
            stores[k % 2].insert(trial(i, trial_id=f"cell-{i}"))  # every thread posts all ids

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert stores[0].count() == 20 and len(set(stores[1].read().trial_id)) == 20
    for s in stores:
        s.close()


def test_sqlite_schema_unchanged(tmp_path):
    """The SQLite file keeps the exact schema training reads (models/data/*.db)."""
    path = tmp_path / "t.sqlite"
    TrialStore(path).close()
    new = sqlite3.connect(path).execute("SELECT sql FROM sqlite_master ORDER BY name").fetchall()
    shipped = sqlite3.connect("file:models/data/inspire-explore.db?mode=ro", uri=True)
    assert new == shipped.execute("SELECT sql FROM sqlite_master ORDER BY name").fetchall()


@pytest.mark.postgres
def test_train_reads_postgres(postgres_url, tmp_path, capsys):
    """`multigrasp train --trials postgresql://...` trains on the same trials as from SQLite."""
    sqlite_path = tmp_path / "t.sqlite"
    from multigrasp.models.train import write_synthetic_trials

    write_synthetic_trials(sqlite_path, 300, HAND, seed=3, num_types=2)
    with TrialStore(sqlite_path) as src, open_store(postgres_url) as dst:
        for b in src.iter_batches():
            for k in range(len(b)):
                dst.insert(
                    Trial(
                        hand=str(b.hand[k]),
                        representation=b.features[k],
                        angle_index=int(b.a[k]),
                        depth_index=int(b.d[k]),
                        grasp_type_index=int(b.c[k]),
                        success=bool(b.success[k]),
                        source=str(b.source[k]),
                        metadata=json.loads(b.metadata[k]),
                        trial_id=str(b.trial_id[k]),
                    )
                )
    cards = []
    for name, trials in (("pg", postgres_url), ("sqlite", str(sqlite_path))):
        out = tmp_path / name
        argv = ["train", "--trials", trials, "--hand", HAND, "--epochs", "2", "--hidden", "16"]
        assert cli_main(argv + ["--holdout", "50", "--seed", "0", "--out", str(out)]) == 0
        cards.append(json.loads((out / CARD_FILE).read_text()))
    capsys.readouterr()
    assert cards[0]["training_data"]["size"] == cards[1]["training_data"]["size"] == 250
    assert cards[0]["metrics"] == cards[1]["metrics"]  # same trials, same seed: same model


def _trial_body(i: int) -> dict:
    t = trial(i)
    return {
        "trial_id": f"k-{i:05d}",
        "hand": HAND,
        "representation": t.representation.tolist(),
        "angle_index": t.angle_index,
        "depth_index": t.depth_index,
        "grasp_type_index": t.grasp_type_index,
        "success": t.success,
        "source": "real",
    }


def test_service_stores_and_reads_back(target, tmp_path):
    settings = Settings(data_dir=tmp_path / "data", database_url=target, preload_hands=[HAND])
    with TestClient(create_app(settings)) as c:
        r = c.post("/v1/trials", json=_trial_body(1))
        assert r.status_code == 201, r.text
        g = c.get("/v1/trials/k-00001")
        assert g.status_code == 200
        body = g.json()
        assert body["trial_id"] == "k-00001" and body["success"] is True
        np.testing.assert_allclose(body["representation"], trial(1).representation, rtol=1e-6)
        assert c.post("/v1/trials", json=_trial_body(1)).status_code == 200  # retried: stored once
        missing = c.get("/v1/trials/k-99999")
        assert missing.status_code == 404
        assert missing.headers["content-type"].startswith("application/problem+json")
        assert missing.json()["code"] == "trial_not_found"
    with open_store(target) as store:
        assert store.count() == 1
    if target.startswith("postgresql://"):
        assert not (tmp_path / "data" / "trials.sqlite").exists()


def test_no_acknowledged_trial_is_lost_on_sigkill(target, tmp_path):
    """Post trials from 4 threads, SIGKILL the server mid-stream: every 201 is in the store."""
    env = {
        "MULTIGRASP_DATABASE_URL": target,
        "MULTIGRASP_PRELOAD_HANDS": f'["{HAND}"]',
        "MULTIGRASP_LOG_LEVEL": "warning",
    }
    srv = ServerProcess(tmp_path / "data", env=env).start()
    acked: list[str] = []
    lock = threading.Lock()
    stop = threading.Event()
    enough = threading.Event()

    def post(k: int) -> None:
        with httpx.Client(base_url=srv.url, timeout=10) as client:
            i = k
            while not stop.is_set():
                try:
                    r = client.post("/v1/trials", json=_trial_body(i))
                except httpx.HTTPError:
                    return  # the server is gone
                if r.status_code == 201:
                    with lock:
                        acked.append(r.json()["trial_id"])
                        if len(acked) >= 60:
                            enough.set()
                i += 4

    threads = [threading.Thread(target=post, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    try:
        assert enough.wait(60), f"too few trials acknowledged: {srv.log_tail()}"
    finally:
        srv.kill()  # mid-stream: requests are in flight
        stop.set()
        for t in threads:
            t.join()
    with open_store(target) as store:
        stored = set(store.read().trial_id)
    missing = set(acked) - stored
    assert not missing, f"{len(missing)} acknowledged trials lost"
    assert len(acked) >= 60
