"""The trial store: durable, idempotent, concurrent-safe, readable as arrays, exportable."""

from __future__ import annotations

import importlib.util
import sqlite3
import threading

import numpy as np
import pytest
from fastapi.testclient import TestClient

from multigrasp.cli import main as cli_main
from multigrasp.service.app import create_app
from multigrasp.service.settings import Settings
from multigrasp.trials import Trial, TrialConflictError, TrialStore, export

A, D = 12, 5


def trial(i: int = 0, **kw) -> Trial:
    rng = np.random.default_rng(i)
    base = dict(
        hand="inspire",
        representation=rng.uniform(0, 1, (A, D, 2)).astype(np.float32),
        angle_index=i % A,
        depth_index=i % D,
        grasp_type_index=i % 16,
        success=bool(i % 2),
        source="sim",
        metadata={"i": i},
    )
    return Trial(**{**base, **kw})


def test_insert_read_count(tmp_path):
    with TrialStore(tmp_path / "t.sqlite") as store:
        for i in range(7):
            store.insert(trial(i))
        store.insert(trial(99, hand="parallel_jaw", grasp_type_index=0))
        assert store.count() == 8 and store.count("inspire") == 7
        assert store.hands() == ["inspire", "parallel_jaw"]
        t = store.read("inspire")
        assert t.features.shape == (7, A, D, 2) and t.features.dtype == np.float32
        np.testing.assert_array_equal(t.features[3], trial(3).representation)
        np.testing.assert_array_equal(t.a, np.arange(7) % A)
        np.testing.assert_array_equal(t.c, np.arange(7) % 16)
        np.testing.assert_array_equal(t.success, np.arange(7) % 2 == 1)
        batches = list(store.iter_batches("inspire", batch_size=3))
        assert [len(b) for b in batches] == [3, 3, 1]
        assert len(store.read("nobody")) == 0


def test_wal_and_full_sync(tmp_path):
    with TrialStore(tmp_path / "t.sqlite") as store:
        conn = store._conn
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert conn.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL


def test_idempotent_insert_and_conflict(tmp_path):
    with TrialStore(tmp_path / "t.sqlite") as store:
        assert store.insert(trial(1, trial_id="abc")) == ("abc", True)
        assert store.insert(trial(1, trial_id="abc")) == ("abc", False)
        assert store.count() == 1
        with pytest.raises(TrialConflictError):
            store.insert(trial(2, trial_id="abc"))
        assert store.get("abc").metadata == {"i": 1}


def test_durable_across_reopen(tmp_path):
    path = tmp_path / "t.sqlite"
    store = TrialStore(path)
    ids = [store.insert(trial(i))[0] for i in range(5)]
    store.close()
    # A different connection (as another process would) sees every acknowledged row.
    assert sqlite3.connect(path).execute("SELECT COUNT(*) FROM trials").fetchone()[0] == 5
    with TrialStore(path) as again:
        assert list(again.read().trial_id) == ids


def test_concurrent_inserts_lose_nothing(tmp_path):
    path = tmp_path / "t.sqlite"
    stores = [TrialStore(path) for _ in range(2)]  # two connections, as two workers

    def work(k: int):
        for i in range(25):
            stores[k % 2].insert(trial(k * 100 + i, trial_id=f"t{k}-{i}"))

    threads = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert stores[0].count() == 200
    assert len(set(stores[1].read().trial_id)) == 200
    for s in stores:
        s.close()


def test_export_npz_and_cli(tmp_path, capsys):
    db = tmp_path / "t.sqlite"
    with TrialStore(db) as store:
        for i in range(4):
            store.insert(trial(i))
        assert export(store, tmp_path / "a.npz") == 4
    z = np.load(tmp_path / "a.npz")
    assert z["features"].shape == (4, A, D, 2)
    assert list(z["success"]) == [False, True, False, True]
    assert cli_main(["trials", "export", "--db", str(db), "--out", str(tmp_path / "b.npz")]) == 0
    assert np.load(tmp_path / "b.npz")["a"].tolist() == [0, 1, 2, 3]
    out = str(tmp_path / "b.parquet")
    code = cli_main(["trials", "export", "--db", str(db), "--out", out])
    if importlib.util.find_spec("pyarrow") is None:
        assert code == 2
        assert "pyarrow" in capsys.readouterr().err
    else:
        assert code == 0
    assert cli_main(["trials", "export", "--db", str(tmp_path / "none.sqlite"), "--out", out]) == 2


def _body(i: int, **kw) -> dict:
    t = trial(i)
    return {
        "trial_id": f"api-{i}",
        "hand": "inspire",
        "representation": t.representation.tolist(),
        "angle_index": t.angle_index,
        "depth_index": t.depth_index,
        "grasp_type_index": t.grasp_type_index,
        "success": t.success,
        "source": "real",
        "metadata": {"object": "mug", "i": i},
        **kw,
    }


def test_api_trials_durable_idempotent_concurrent(tmp_path):
    settings = Settings(data_dir=tmp_path, pool_size=1)
    with TestClient(create_app(settings)) as c:
        r = c.post("/v1/trials", json=_body(0))
        assert r.status_code == 201 and r.json() == {
            "trial_id": "api-0",
            "created": True,
            "hand": "inspire",
            "count": 1,
        }
        again = c.post("/v1/trials", json=_body(0))
        assert again.status_code == 200 and again.json()["created"] is False
        conflict = c.post("/v1/trials", json=_body(0, success=not _body(0)["success"]))
        assert conflict.status_code == 409 and conflict.json()["code"] == "trial_conflict"
        no_id = c.post("/v1/trials", json={**_body(1), "trial_id": None})
        assert no_id.status_code == 201 and len(no_id.json()["trial_id"]) == 32

        statuses: list[int] = []

        def post(k: int):
            for i in range(10):
                statuses.append(c.post("/v1/trials", json=_body(100 + 10 * k + i)).status_code)

        threads = [threading.Thread(target=post, args=(k,)) for k in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert statuses == [201] * 60
    # The app is closed; a new one on the same data folder reads every acknowledged trial.
    with TrialStore(settings.trials_path) as store:
        assert store.count("inspire") == 62
        t = store.read("inspire")
        assert t.features.shape == (62, A, D, 2)
    with TestClient(create_app(settings)) as c:
        assert c.post("/v1/trials", json=_body(5)).json()["count"] == 63
