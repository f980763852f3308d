"""The trial store of docs/design.md §12: one row per executed grasp, in SQLite or PostgreSQL.

SQLite in WAL mode with ``synchronous=FULL``: :meth:`TrialStore.insert` returns only after the
row's commit reached the disk, so an acknowledged trial survives a crash or power loss. The
representation (A×D×2 float32) is stored as a little-endian blob; the indices ``a, d, c`` and
the outcome are columns, so training reads a hand's trials as arrays (:meth:`TrialStore.read`,
:meth:`TrialStore.iter_batches`). A client-chosen ``trial_id`` makes a retried insert a no-op.

:func:`open_store` opens either from one string: a path (or ``sqlite:///path``) is the SQLite
file of :class:`TrialStore`; a ``postgresql://`` URL is :class:`SqlTrialStore`, the same table
through SQLAlchemy for a fleet of cells that pools its trials. Both answer the same methods with
the same rows.

It lives beside ``errors`` in the package core, not in ``service``, because the service (which
records trials), the simulator (which collects them) and the trainer in ``models`` (which reads
them) all use it, and ``models`` must not import ``service``.
"""

from __future__ import annotations

import json
import re
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS trials (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    trial_id TEXT NOT NULL UNIQUE,
    created_at REAL NOT NULL,
    hand TEXT NOT NULL,
    num_angles INTEGER NOT NULL,
    num_depths INTEGER NOT NULL,
    representation BLOB NOT NULL,
    angle_index INTEGER NOT NULL,
    depth_index INTEGER NOT NULL,
    grasp_type_index INTEGER NOT NULL,
    success INTEGER NOT NULL,
    source TEXT NOT NULL,
    request_id TEXT,
    metadata TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS trials_by_hand ON trials (hand, seq);
"""

_COLUMNS = (
    "seq, trial_id, created_at, hand, num_angles, num_depths, representation, angle_index, "
    "depth_index, grasp_type_index, success, source, request_id, metadata"
)


class TrialConflictError(ValueError):
    """A trial_id already stored with different content."""


@dataclass
class Trial:
    """One executed grasp. representation (A,D,2) float32; a < A, d < D, c < the hand's C."""

    hand: str
    representation: np.ndarray
    angle_index: int
    depth_index: int
    grasp_type_index: int
    success: bool
    source: str = "real"
    metadata: dict[str, Any] = field(default_factory=dict)
    request_id: str | None = None
    trial_id: str | None = None

    def __post_init__(self) -> None:
        rep = np.asarray(self.representation, dtype="<f4")
        if rep.ndim != 3 or rep.shape[2] != 2:
            raise ValueError(f"representation must have shape (A, D, 2); got {rep.shape}")
        self.representation = rep

    def _content(self) -> tuple:
        return (
            self.hand,
            self.representation.shape[:2],
            self.representation.tobytes(),
            int(self.angle_index),
            int(self.depth_index),
            int(self.grasp_type_index),
            bool(self.success),
            self.source,
            self.request_id,
            json.dumps(self.metadata, sort_keys=True, allow_nan=False),
        )


@dataclass
class TrialArrays:
    """N trials as arrays, in insertion order.

    features (N,A,D,2) float32; a, d, c (N,) int64; success (N,) bool; trial_id, hand, source
    (N,) str; created_at (N,) float64 Unix seconds; metadata: N JSON strings.
    """

    features: np.ndarray
    a: np.ndarray
    d: np.ndarray
    c: np.ndarray
    success: np.ndarray
    trial_id: np.ndarray
    hand: np.ndarray
    source: np.ndarray
    created_at: np.ndarray
    request_id: np.ndarray
    metadata: np.ndarray

    def __len__(self) -> int:
        return len(self.a)


class TrialStore:
    """The SQLite store. Thread-safe: one connection, writes serialised by a lock; several
    processes may share one file (WAL, busy timeout)."""

    def __init__(self, path: str | Path, timeout_s: float = 30.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._conn = sqlite3.connect(
            self.path, timeout=timeout_s, check_same_thread=False, isolation_level=None
        )
        with self._lock:
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=FULL")
            self._conn.execute(f"PRAGMA busy_timeout={int(timeout_s * 1000)}")
            self._conn.executescript(_SCHEMA)
            # Only when it differs: a write bumps the file's change counter, and a store that
            # is only read (training from the shipped set) must stay byte-identical.
            if self._conn.execute("PRAGMA user_version").fetchone()[0] != SCHEMA_VERSION:
                self._conn.execute(f"PRAGMA user_version={SCHEMA_VERSION}")

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def __enter__(self) -> TrialStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def insert(self, trial: Trial) -> tuple[str, bool]:
        """Store one trial; returns (trial_id, created). Durable when it returns.

        With a ``trial_id`` that is already stored, nothing is written and ``created`` is False
        when the content matches; a different content raises TrialConflictError.
        """
        trial_id = trial.trial_id or uuid.uuid4().hex
        row = tuple(_insert_row(trial, trial_id).values())
        with self._lock:
            cur = self._conn.execute(
                "INSERT INTO trials (trial_id, created_at, hand, num_angles, num_depths, "
                "representation, angle_index, depth_index, grasp_type_index, success, source, "
                "request_id, metadata) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?) "
                "ON CONFLICT(trial_id) DO NOTHING",
                row,
            )
            created = cur.rowcount == 1
            old = None if created else self._get(trial_id)
        if old is not None and old._content() != trial._content():
            raise TrialConflictError(f"trial {trial_id!r} is already stored with other content")
        return trial_id, created

    def get(self, trial_id: str) -> Trial | None:
        """One stored trial, or None."""
        with self._lock:
            return self._get(trial_id)

    def _get(self, trial_id: str) -> Trial | None:
        r = self._conn.execute(
            f"SELECT {_COLUMNS} FROM trials WHERE trial_id = ?", (trial_id,)
        ).fetchone()
        if r is None:
            return None
        return _row_trial(r)

    def count(self, hand: str | None = None) -> int:
        """Number of stored trials (of one hand, or all)."""
        with self._lock:
            if hand is None:
                return self._conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
            q = "SELECT COUNT(*) FROM trials WHERE hand = ?"
            return self._conn.execute(q, (hand,)).fetchone()[0]

    def hands(self) -> list[str]:
        """Hands with at least one trial (sorted)."""
        with self._lock:
            rows = self._conn.execute("SELECT DISTINCT hand FROM trials ORDER BY hand").fetchall()
        return [r[0] for r in rows]

    def iter_batches(
        self, hand: str | None = None, batch_size: int = 4096
    ) -> Iterator[TrialArrays]:
        """Trials (of one hand, or all) in insertion order, ``batch_size`` at a time."""
        last = 0
        where = "seq > ?" + (" AND hand = ?" if hand is not None else "")
        while True:
            args: tuple = (last,) + ((hand,) if hand is not None else ())
            with self._lock:
                rows = self._conn.execute(
                    f"SELECT {_COLUMNS} FROM trials WHERE {where} ORDER BY seq LIMIT ?",
                    (*args, batch_size),
                ).fetchall()
            if not rows:
                return
            last = rows[-1][0]
            yield _arrays(rows)

    def read(self, hand: str | None = None) -> TrialArrays:
        """Every trial (of one hand, or all) as arrays; all must share A and D."""
        batches = list(self.iter_batches(hand))
        if not batches:
            return _arrays([])
        return TrialArrays(
            **{
                k: np.concatenate([getattr(b, k) for b in batches])
                for k in TrialArrays.__dataclass_fields__
            }
        )


def _row_trial(r) -> Trial:
    """A Trial from one row in ``_COLUMNS`` order."""
    return Trial(
        hand=r[3],
        representation=np.frombuffer(bytes(r[6]), "<f4").reshape(r[4], r[5], 2),
        angle_index=r[7],
        depth_index=r[8],
        grasp_type_index=r[9],
        success=bool(r[10]),
        source=r[11],
        request_id=r[12],
        metadata=json.loads(r[13]),
        trial_id=r[1],
    )


def _insert_row(trial: Trial, trial_id: str) -> dict[str, Any]:
    """The column values of a new row (all but ``seq``)."""
    A, D = trial.representation.shape[:2]
    return dict(
        trial_id=trial_id,
        created_at=time.time(),
        hand=trial.hand,
        num_angles=A,
        num_depths=D,
        representation=trial.representation.tobytes(),
        angle_index=int(trial.angle_index),
        depth_index=int(trial.depth_index),
        grasp_type_index=int(trial.grasp_type_index),
        success=int(bool(trial.success)),
        source=trial.source,
        request_id=trial.request_id,
        metadata=json.dumps(trial.metadata, sort_keys=True, allow_nan=False),
    )


def is_url(target: str | Path) -> bool:
    """True for a database URL (``scheme://...``), False for a file path."""
    return isinstance(target, str) and "://" in target


def describe(target: str | Path) -> str:
    """``target`` for messages and logs: a URL with its password masked."""
    if not is_url(target):
        return str(target)
    return re.sub(r"(://[^:/@]*:)[^@/]*@", r"\1***@", str(target))


def open_store(target: str | Path) -> TrialStore | SqlTrialStore:
    """The trial store at ``target``: a SQLite path, ``sqlite:///path`` or ``postgresql://...``."""
    if not is_url(target):
        return TrialStore(target)
    scheme = str(target).split("://", 1)[0].lower()
    if scheme == "sqlite":
        return TrialStore(str(target).split("://", 1)[1].removeprefix("/") or "trials.sqlite")
    if scheme.split("+", 1)[0] in ("postgresql", "postgres"):
        return SqlTrialStore(str(target))
    raise ValueError(f"unsupported trial store URL scheme {scheme!r}; use postgresql:// or a path")


class SqlTrialStore:
    """The trial table in PostgreSQL through SQLAlchemy: the schema, semantics and methods of
    :class:`TrialStore`.

    ``insert`` returns after the transaction committed with ``synchronous_commit=on`` (the
    server flushed its WAL), so an acknowledged trial survives a crash of either side; a
    repeated ``trial_id`` is ``ON CONFLICT DO NOTHING``, so several services may post the same
    retried trial. ``postgresql://`` URLs use the psycopg (3) driver.
    """

    def __init__(self, url: str, timeout_s: float = 30.0, connect_retry_s: float = 60.0):
        import sqlalchemy as sa
        from sqlalchemy.engine import make_url

        u = make_url(url)
        if u.drivername in ("postgresql", "postgres"):
            u = u.set(drivername="postgresql+psycopg")
        self.url = u.render_as_string(hide_password=True)
        self._sa = sa
        self._engine = sa.create_engine(
            u,
            pool_pre_ping=True,
            connect_args={
                "connect_timeout": int(timeout_s),
                # Durable before the 2xx whatever the server's default says.
                "options": "-c synchronous_commit=on",
            },
        )
        md = sa.MetaData()
        self._table = sa.Table(
            "trials",
            md,
            sa.Column("seq", sa.BigInteger, sa.Identity(), primary_key=True),
            sa.Column("trial_id", sa.Text, nullable=False, unique=True),
            sa.Column("created_at", sa.Float(53), nullable=False),
            sa.Column("hand", sa.Text, nullable=False),
            sa.Column("num_angles", sa.Integer, nullable=False),
            sa.Column("num_depths", sa.Integer, nullable=False),
            sa.Column("representation", sa.LargeBinary, nullable=False),
            sa.Column("angle_index", sa.Integer, nullable=False),
            sa.Column("depth_index", sa.Integer, nullable=False),
            sa.Column("grasp_type_index", sa.Integer, nullable=False),
            sa.Column("success", sa.Integer, nullable=False),
            sa.Column("source", sa.Text, nullable=False),
            sa.Column("request_id", sa.Text),
            sa.Column("metadata", sa.Text, nullable=False),
            sa.Index("trials_by_hand", "hand", "seq"),
        )
        t = self._table
        self._cols = [t.c[name.strip()] for name in _COLUMNS.split(",")]
        # The database may still be starting (a compose stack starts both at once): retry the
        # first connection for up to connect_retry_s.
        deadline = time.monotonic() + connect_retry_s
        while True:
            try:
                with self._engine.begin() as conn:
                    # Two services starting at once may both try to create the table.
                    conn.execute(sa.text("SELECT pg_advisory_xact_lock(7231)"))
                    md.create_all(conn)
                break
            except sa.exc.OperationalError:
                if time.monotonic() > deadline:
                    self._engine.dispose()
                    raise
                time.sleep(1.0)

    def close(self) -> None:
        self._engine.dispose()

    def __enter__(self) -> SqlTrialStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def insert(self, trial: Trial) -> tuple[str, bool]:
        """Store one trial; returns (trial_id, created). Durable (committed) when it returns."""
        from sqlalchemy.dialects.postgresql import insert

        trial_id = trial.trial_id or uuid.uuid4().hex
        stmt = insert(self._table).values(**_insert_row(trial, trial_id))
        stmt = stmt.on_conflict_do_nothing(index_elements=["trial_id"])
        stmt = stmt.returning(self._table.c.seq)  # a row back: this call inserted it
        with self._engine.begin() as conn:
            created = conn.execute(stmt).first() is not None
        if not created:
            old = self.get(trial_id)
            if old is not None and old._content() != trial._content():
                raise TrialConflictError(
                    f"trial {trial_id!r} is already stored with other content"
                )
        return trial_id, created

    def _select(self):
        return self._sa.select(*self._cols)

    def get(self, trial_id: str) -> Trial | None:
        """One stored trial, or None."""
        q = self._select().where(self._table.c.trial_id == trial_id)
        with self._engine.connect() as conn:
            r = conn.execute(q).first()
        return None if r is None else _row_trial(r)

    def count(self, hand: str | None = None) -> int:
        """Number of stored trials (of one hand, or all)."""
        sa, t = self._sa, self._table
        q = sa.select(sa.func.count()).select_from(t)
        if hand is not None:
            q = q.where(t.c.hand == hand)
        with self._engine.connect() as conn:
            return int(conn.execute(q).scalar_one())

    def hands(self) -> list[str]:
        """Hands with at least one trial (sorted)."""
        t = self._table
        q = self._sa.select(t.c.hand).distinct().order_by(t.c.hand)
        with self._engine.connect() as conn:
            return [r[0] for r in conn.execute(q)]

    def iter_batches(
        self, hand: str | None = None, batch_size: int = 4096
    ) -> Iterator[TrialArrays]:
        """Trials (of one hand, or all) in insertion order, ``batch_size`` at a time."""
        t, last = self._table, 0
        while True:
            q = self._select().where(t.c.seq > last)
            if hand is not None:
                q = q.where(t.c.hand == hand)
            with self._engine.connect() as conn:
                rows = [tuple(r) for r in conn.execute(q.order_by(t.c.seq).limit(batch_size))]
            if not rows:
                return
            last = rows[-1][0]
            yield _arrays([(*r[:6], bytes(r[6]), *r[7:]) for r in rows])

    read = TrialStore.read


def _arrays(rows: list) -> TrialArrays:
    shapes = {(r[4], r[5]) for r in rows}
    if len(shapes) > 1:
        raise ValueError(f"trials mix representation shapes {sorted(shapes)}; read one hand")
    A, D = shapes.pop() if shapes else (0, 0)
    feats = np.frombuffer(b"".join(r[6] for r in rows), "<f4").reshape(len(rows), A, D, 2)
    col = [list(c) for c in zip(*rows, strict=True)] if rows else [[] for _ in range(14)]
    return TrialArrays(
        features=feats.astype(np.float32),
        a=np.asarray(col[7], np.int64),
        d=np.asarray(col[8], np.int64),
        c=np.asarray(col[9], np.int64),
        success=np.asarray(col[10], bool),
        trial_id=np.asarray(col[1], str),
        hand=np.asarray(col[3], str),
        source=np.asarray(col[11], str),
        created_at=np.asarray(col[2], np.float64),
        request_id=np.asarray(["" if v is None else v for v in col[12]], str),
        metadata=np.asarray(col[13], str),
    )


def export(store: TrialStore | SqlTrialStore, out: str | Path, hand: str | None = None) -> int:
    """Write the trials (of one hand, or all) to ``.npz`` or ``.parquet``; returns the count.

    npz: the arrays of :class:`TrialArrays` (features N×A×D×2). Parquet (needs pyarrow): one
    row per trial, ``features`` as a flat list of A·D·2 floats with ``num_angles``/``num_depths``
    columns to reshape it.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".npz", ".parquet"):
        raise ValueError(f"unsupported export format {suffix!r}; use .npz or .parquet")
    if suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise RuntimeError(
                "Parquet export needs pyarrow (pip install pyarrow); .npz works without it"
            ) from None
    t = store.read(hand)
    out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".npz":
        np.savez(out, **{k: getattr(t, k) for k in TrialArrays.__dataclass_fields__})
        return len(t)
    N = len(t)
    A, D = t.features.shape[1:3] if N else (0, 0)
    table = pa.table(
        {
            "trial_id": t.trial_id.tolist(),
            "hand": t.hand.tolist(),
            "created_at": t.created_at,
            "num_angles": np.full(N, A, np.int32),
            "num_depths": np.full(N, D, np.int32),
            "features": pa.FixedSizeListArray.from_arrays(
                pa.array(t.features.reshape(-1)), max(A * D * 2, 1)
            )
            if N
            else pa.array([], pa.list_(pa.float32())),
            "angle_index": t.a,
            "depth_index": t.d,
            "grasp_type_index": t.c,
            "success": t.success,
            "source": t.source.tolist(),
            "request_id": t.request_id.tolist(),
            "metadata": t.metadata.tolist(),
        }
    )
    pq.write_table(table, out)
    return N
