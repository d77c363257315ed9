"""The result store of a grid study: one SQLite file, one transaction per gait result.

Schema (version :data:`SCHEMA_VERSION`):

- ``store_schema(format, version)``: one row, ``format = 'coupling-explorer-result-store'``;
- ``params(params_fp, params_json)``: the full model parameter set behind each fingerprint;
- ``results``: one row per grid point and study, keyed by
  ``(objective, preset, params_fp, dv, dD, iv, iD)``, where ``v = iv * dv`` and ``D = iD * dD``
  (:mod:`explorer.study.grid`). ``ok = 1`` rows are solved gaits and hold the full gait file text
  (:func:`explorer.gait.gait_text`) in ``gait_json``; ``ok = 0`` rows are failed attempts, with the
  solver's status and message and no gait (a ``CHECK`` constraint enforces ``gait_json IS NULL``).
  Both carry the summary columns ``speed, step_length, step_period, scot, j_coup, iterations,
  solve_time_s, status`` and a JSON solver summary, and ``hzd_consistent`` (1: solved with the virtual
  constraint in the NLP; added on open to stores written before it, whose rows are all 0). A store
  holds one mode: :meth:`ResultStore.check_mode` refuses a study of the other.
- ``speed_screen``: the passes of the speed-level screen (:mod:`explorer.study.screen`), one row
  per speed and pass, keyed by ``(preset, params_fp, dv, iv, pass)`` (the relaxation does not
  depend on the objective or on ``dD``). ``converged = 1`` rows hold the smallest peak torque found
  and the NLP solution (``solution_json``, for warm starts; a relaxed solution, never a gait of the
  study). The table is created on open where it is missing, so stores written before it existed
  (same schema version) gain it; older readers ignore it.

The file is in WAL mode with ``synchronous = NORMAL``: a committed result survives a killed process
(``kill -9``), an interrupted transaction leaves nothing, and readers never block the writer. Only
one process (the study's parent) writes; run one study per store at a time (two concurrent runs
would waste solves on the same points, though the primary key keeps every point to one row).
Nothing read from a store is unpickled or evaluated: gaits are parsed and validated by
:func:`explorer.gait.parse_gait_text`.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import sqlite3
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from ..files import atomic_write_text
from ..gait import Gait, parse_gait_text
from ..jsonio import json_safe
from ..optimize.result import OptimizeResult

__all__ = ["SCHEMA_VERSION", "STORE_FORMAT", "StoreError", "StudyKey", "GridRecord", "ScreenRecord", "ResultStore",
           "params_fingerprint", "json_safe", "CSV_COLUMNS"]

SCHEMA_VERSION = 1
STORE_FORMAT = "coupling-explorer-result-store"
SQLITE_MAGIC = b"SQLite format 3\x00"

_SCHEMA = """
CREATE TABLE store_schema (
    format  TEXT NOT NULL,
    version INTEGER NOT NULL
);
CREATE TABLE params (
    params_fp   TEXT PRIMARY KEY,
    params_json TEXT NOT NULL
);
CREATE TABLE results (
    objective    TEXT NOT NULL,
    preset       TEXT NOT NULL,
    params_fp    TEXT NOT NULL REFERENCES params(params_fp),
    dv           TEXT NOT NULL,
    dD           TEXT NOT NULL,
    iv           INTEGER NOT NULL,
    iD           INTEGER NOT NULL,
    ok           INTEGER NOT NULL CHECK (ok IN (0, 1)),
    status       TEXT NOT NULL,
    message      TEXT NOT NULL,
    speed        REAL NOT NULL,
    step_length  REAL NOT NULL,
    step_period  REAL,
    scot         REAL,
    j_coup       REAL,
    iterations   INTEGER,
    solve_time_s REAL,
    max_defect   REAL,
    guess        TEXT,
    warm_from    TEXT,
    attempts     INTEGER NOT NULL DEFAULT 1,
    summary_json TEXT NOT NULL,
    gait_json    TEXT,
    updated_at   TEXT NOT NULL,
    PRIMARY KEY (objective, preset, params_fp, dv, dD, iv, iD),
    CHECK ((ok = 1 AND gait_json IS NOT NULL) OR (ok = 0 AND gait_json IS NULL))
);
"""

_SCREEN_TABLE = """
CREATE TABLE IF NOT EXISTS speed_screen (
    preset        TEXT NOT NULL,
    params_fp     TEXT NOT NULL REFERENCES params(params_fp),
    dv            TEXT NOT NULL,
    iv            INTEGER NOT NULL,
    pass          TEXT NOT NULL CHECK (pass IN ('cold', 'up', 'down')),
    speed         REAL NOT NULL,
    converged     INTEGER NOT NULL CHECK (converged IN (0, 1)),
    peak_torque   REAL,
    step_length   REAL,
    step_period   REAL,
    status        TEXT NOT NULL,
    message       TEXT NOT NULL,
    warm_from     REAL,
    solves        INTEGER NOT NULL,
    iterations    INTEGER,
    solve_time_s  REAL,
    attempts_json TEXT NOT NULL,
    solution_json TEXT,
    updated_at    TEXT NOT NULL,
    PRIMARY KEY (preset, params_fp, dv, iv, pass),
    CHECK ((converged = 1 AND peak_torque IS NOT NULL AND solution_json IS NOT NULL)
           OR (converged = 0 AND peak_torque IS NULL AND solution_json IS NULL))
)
"""

CSV_COLUMNS = ("objective", "preset", "params_fp", "dv", "dD", "iv", "iD", "ok", "status", "speed", "step_length",
               "step_period", "scot", "j_coup", "iterations", "solve_time_s", "max_defect", "guess", "warm_from",
               "attempts", "message")


class StoreError(Exception):
    """A file that cannot be used as a result store; the message says what to do."""


def params_fingerprint(params: Mapping[str, float]) -> str:
    """A short, stable fingerprint of a full parameter set (sorted names, exact float reprs)."""
    canon = json.dumps({k: float(v) for k, v in sorted(params.items())}, sort_keys=True)
    return hashlib.sha256(canon.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class StudyKey:
    """Which study a result belongs to: everything but the grid point."""

    objective: str
    preset: str
    params_fp: str
    dv: str
    dD: str


@dataclass(frozen=True)
class GridRecord:
    """One grid point of a study, as stored and as read back: the optimiser's own record of it
    (:class:`explorer.optimize.OptimizeResult`: status, message and figures; its gait is never
    kept here, see ``gait_json``), where its warm start came from, and, read back, the study it
    belongs to (``key``) and how many attempts the store has seen.

    ``gait_json`` is the gait file text of a solved point on its way into the store (a failed
    result never has one); read back it is ``None`` (:meth:`ResultStore.gait` parses it on request).
    ``summary`` is what the store keeps as the point's JSON summary (default: ``result.to_json()``)."""

    iv: int
    iD: int
    result: OptimizeResult
    warm_from: str | None = None
    gait_json: str | None = None
    summary: Mapping[str, Any] | None = None
    study: StudyKey | None = None
    attempts: int = 1
    hzd_consistent: bool = False  # solved with the virtual constraint in the NLP (``study grid --hzd-consistent``)

    def __post_init__(self) -> None:
        if not self.result.success and self.gait_json is not None:
            raise ValueError("a failed result has no gait")
        if self.result.gait is not None:
            raise ValueError("a grid record keeps its gait as text (gait_json), not as a Gait")

    @property
    def ok(self) -> bool:
        """A solved gait (a failed attempt otherwise)."""
        return self.result.success

    @property
    def key(self) -> StudyKey:
        """The study of a record read from a store."""
        if self.study is None:
            raise ValueError("this record was not read from a store: it has no study key")
        return self.study


@dataclass(frozen=True)
class ScreenRecord:
    """One pass of the speed-level screen at one speed (:mod:`explorer.study.screen`): the relaxed
    ``min-peak-torque`` problem with ``D`` free, from a cold start (``pass_ = 'cold'``) or continued
    from the neighbouring speed below (``'up'``) or above (``'down'``), warm-started at ``warm_from``.

    ``peak_torque`` and ``solution`` (the NLP solution, for the next warm start) are ``None`` unless
    ``converged``; ``solves`` is the number of IPOPT solves (0 for a continuation pass with nothing
    to continue from); ``attempts`` the per-start statuses.
    """

    iv: int
    speed: float
    pass_: str
    converged: bool
    peak_torque: float | None
    step_length: float | None
    step_period: float | None
    status: str
    message: str
    warm_from: float | None
    solves: int
    iterations: int | None
    solve_time_s: float | None
    attempts: list[dict[str, Any]]
    solution: tuple[float, ...] | None = None


def _finite_or_none(x: Any) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _nan(x: Any) -> float:
    return math.nan if x is None else float(x)


def _record(key: StudyKey, iv: int, iD: int, ok: int, status: str, message: str, speed: float, step_length: float,
            step_period: float | None, scot: float | None, j_coup: float | None, iterations: int | None,
            solve_time_s: float | None, max_defect: float | None, guess: str | None, warm_from: str | None,
            attempts: int, hzd_consistent: int) -> GridRecord:
    """A row of ``results`` as the record it was stored from (figures the row has not are NaN)."""
    result = OptimizeResult(bool(ok), status, message, None, iterations, _nan(solve_time_s), _nan(max_defect), {}, [],
                            float(speed), float(step_length), _nan(step_period), _nan(scot), _nan(j_coup), guess,
                            key.objective, key.preset, [])
    return GridRecord(int(iv), int(iD), result, warm_from, study=key, attempts=int(attempts),
                      hzd_consistent=bool(hzd_consistent))


def _check_file(path: Path) -> bool:
    """Whether ``path`` already holds data; raises :class:`StoreError` for a file that is not SQLite."""
    if not path.exists():
        return False
    if path.is_dir():
        raise StoreError(f"{path} is a directory; give --store a file name")
    if not path.is_file():  # a FIFO or a device: never opened (a FIFO would block)
        raise StoreError(f"{path} is not a regular file; give --store a file name")
    if path.stat().st_size == 0:
        return False
    with path.open("rb") as fh:
        head = fh.read(len(SQLITE_MAGIC))
    if head != SQLITE_MAGIC:
        raise StoreError(f"{path} is not a result store (not an SQLite database); give --store a new file name")
    return True


class ResultStore:
    """A grid study's SQLite result store. Open with :meth:`open`; use as a context manager."""

    def __init__(self, path: Path, conn: sqlite3.Connection) -> None:
        self.path = path
        self._conn = conn

    @classmethod
    def open(cls, path: str | Path, *, create: bool = True) -> ResultStore:
        """Open (or, with ``create``, create) a store; :class:`StoreError` if the file is not a store
        or has another schema version."""
        p = Path(path)
        existed = _check_file(p)
        if not existed and not create:
            raise StoreError(f"no result store at {p}; run `coupling-explorer study grid --store {p}` first")
        if not existed and not p.parent.exists():
            raise StoreError(f"the directory of --store {p} does not exist")
        try:
            conn = sqlite3.connect(p, isolation_level=None, timeout=30.0)
        except sqlite3.Error as exc:
            raise StoreError(f"cannot open result store {p}: {exc}") from None
        store = cls(p, conn)
        try:
            store._prepare(existed)
        except sqlite3.DatabaseError as exc:
            conn.close()
            raise StoreError(f"{p} is not a usable result store ({exc}); give --store a new file name") from None
        except BaseException:
            conn.close()
            raise
        return store

    def _prepare(self, existed: bool) -> None:
        c = self._conn
        c.execute("PRAGMA busy_timeout = 30000")
        tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "store_schema" not in tables:
            if tables:
                raise StoreError(f"{self.path} is an SQLite database but not a coupling-explorer result store "
                                 f"(tables: {', '.join(sorted(tables))}); give --store a new file name")
            if c.execute("PRAGMA journal_mode = WAL").fetchone()[0].lower() != "wal":
                raise StoreError(f"cannot put {self.path} in WAL mode (a network file system?); use a local file")
            c.execute("BEGIN IMMEDIATE")
            try:
                again = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
                if not again:  # nobody created it meanwhile
                    for stmt in _SCHEMA.split(";"):
                        if stmt.strip():
                            c.execute(stmt)
                    c.execute("INSERT INTO store_schema (format, version) VALUES (?, ?)",
                              (STORE_FORMAT, SCHEMA_VERSION))
                c.execute("COMMIT")
            except BaseException:
                c.execute("ROLLBACK")
                raise
        row = c.execute("SELECT format, version FROM store_schema").fetchall()
        if len(row) != 1 or row[0][0] != STORE_FORMAT:
            raise StoreError(f"{self.path} is not a coupling-explorer result store (bad store_schema table); "
                             "give --store a new file name")
        version = row[0][1]
        if version != SCHEMA_VERSION:
            raise StoreError(f"{self.path} has store schema version {version!r}, this version of coupling-explorer "
                             f"reads version {SCHEMA_VERSION}; use a matching version or a new --store file")
        if c.execute("PRAGMA journal_mode").fetchone()[0].lower() != "wal":
            c.execute("PRAGMA journal_mode = WAL")
        c.execute("PRAGMA synchronous = NORMAL")
        c.execute(_SCREEN_TABLE)
        if "hzd_consistent" not in {r[1] for r in c.execute("PRAGMA table_info(results)")}:
            try:  # a store written before the option: every row of it is of the free optimisation
                c.execute("ALTER TABLE results ADD COLUMN hzd_consistent INTEGER NOT NULL DEFAULT 0 "
                          "CHECK (hzd_consistent IN (0, 1))")
            except sqlite3.OperationalError:
                if "hzd_consistent" not in {r[1] for r in c.execute("PRAGMA table_info(results)")}:
                    raise  # not another process adding it at the same moment

    def hzd_consistent(self) -> bool | None:
        """Whether the store's gaits come from the HZD-consistent optimisation (``None``: no rows yet)."""
        modes = {bool(r[0]) for r in self._conn.execute("SELECT DISTINCT hzd_consistent FROM results")}
        if len(modes) > 1:
            raise StoreError(f"{self.path} mixes free and HZD-consistent results (written by hand?); "
                             "give --store a new file name")
        return modes.pop() if modes else None

    def check_mode(self, hzd_consistent: bool) -> None:
        """Refuse a study whose optimisation mode differs from the gaits already in the store."""
        have = self.hzd_consistent()
        if have is not None and have != hzd_consistent:
            held, asked = (("HZD-consistent", "free") if have else ("free", "HZD-consistent"))
            raise StoreError(f"{self.path} holds gaits of the {held} optimisation; an {asked} study needs its own "
                             f"store: give --store a new file name" + ("" if have else
                                                                        " (or drop --hzd-consistent)"))

    # lifecycle ---------------------------------------------------------------------------------
    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # writing -----------------------------------------------------------------------------------
    def register_params(self, params: Mapping[str, float]) -> str:
        """Record a full parameter set; returns its fingerprint."""
        fp = params_fingerprint(params)
        text = json.dumps({k: float(v) for k, v in sorted(params.items())}, sort_keys=True)
        with self._transaction():
            self._conn.execute("INSERT OR IGNORE INTO params (params_fp, params_json) VALUES (?, ?)", (fp, text))
        return fp

    def put(self, key: StudyKey, record: GridRecord) -> None:
        """Store one result in one transaction. A solved gait is never replaced; a failed attempt is
        replaced by a newer attempt (``attempts`` counts them)."""
        with self._transaction():
            self._insert(key, record)

    def _insert(self, key: StudyKey, rec: GridRecord) -> None:
        o = rec.result
        if o.success and not rec.gait_json:
            raise ValueError("a solved point needs its gait text")
        summary = json.dumps(json_safe(dict(o.to_json() if rec.summary is None else rec.summary)), sort_keys=True,
                             allow_nan=False)
        row = (key.objective, key.preset, key.params_fp, key.dv, key.dD, int(rec.iv), int(rec.iD), int(bool(o.success)),
               str(o.status), str(o.message), float(o.speed), float(o.step_length), _finite_or_none(o.step_period),
               _finite_or_none(o.scot), _finite_or_none(o.j_coup), None if o.iterations is None else int(o.iterations),
               _finite_or_none(o.solve_time_s), _finite_or_none(o.max_defect), o.guess, rec.warm_from, summary,
               rec.gait_json if o.success else None, datetime.now(UTC).isoformat(timespec="seconds"),
               int(rec.hzd_consistent))
        self._conn.execute(
            "INSERT INTO results (objective, preset, params_fp, dv, dD, iv, iD, ok, status, message, speed, "
            "step_length, step_period, scot, j_coup, iterations, solve_time_s, max_defect, guess, warm_from, "
            "summary_json, gait_json, updated_at, hzd_consistent) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, "
            "?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
            "ON CONFLICT (objective, preset, params_fp, dv, dD, iv, iD) DO UPDATE SET "
            "ok = excluded.ok, status = excluded.status, message = excluded.message, speed = excluded.speed, "
            "step_length = excluded.step_length, step_period = excluded.step_period, scot = excluded.scot, "
            "j_coup = excluded.j_coup, iterations = excluded.iterations, solve_time_s = excluded.solve_time_s, "
            "max_defect = excluded.max_defect, guess = excluded.guess, warm_from = excluded.warm_from, "
            "summary_json = excluded.summary_json, gait_json = excluded.gait_json, "
            "updated_at = excluded.updated_at, hzd_consistent = excluded.hzd_consistent, "
            "attempts = results.attempts + 1 "
            "WHERE results.ok = 0", row)

    def put_many(self, key: StudyKey, records: list[GridRecord]) -> None:
        """Store several failed attempts in one transaction (the points of a speed the speed screen
        rules out: all of them or none)."""
        if any(r.ok for r in records):
            raise ValueError("put_many stores failed attempts only; store each gait with put")
        with self._transaction():
            for r in records:
                self._insert(key, r)

    def put_screen(self, preset: str, params_fp: str, dv: str, record: ScreenRecord) -> None:
        """Store one pass of the speed screen in one transaction (a newer pass replaces an older one)."""
        r = record
        if r.converged != (r.solution is not None) or r.converged != (r.peak_torque is not None):
            raise ValueError("a converged screen pass has a peak torque and a solution, another has neither")
        row = (preset, params_fp, dv, int(r.iv), r.pass_, float(r.speed), int(r.converged),
               _finite_or_none(r.peak_torque), _finite_or_none(r.step_length), _finite_or_none(r.step_period),
               str(r.status), str(r.message), _finite_or_none(r.warm_from), int(r.solves),
               None if r.iterations is None else int(r.iterations), _finite_or_none(r.solve_time_s),
               json.dumps(json_safe(list(r.attempts)), sort_keys=True, allow_nan=False),
               None if r.solution is None else json.dumps([float(x) for x in r.solution], allow_nan=False),
               datetime.now(UTC).isoformat(timespec="seconds"))
        with self._transaction():
            self._conn.execute(
                "INSERT OR REPLACE INTO speed_screen (preset, params_fp, dv, iv, pass, speed, converged, peak_torque, "
                "step_length, step_period, status, message, warm_from, solves, iterations, solve_time_s, "
                "attempts_json, solution_json, updated_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, "
                "?, ?)", row)

    def screen_records(self, preset: str, params_fp: str, dv: str) -> dict[tuple[int, str], ScreenRecord]:
        """``{(iv, pass): record}`` for every stored speed-screen pass of a preset, parameter set and ``dv``."""
        cur = self._conn.execute(
            "SELECT iv, pass, speed, converged, peak_torque, step_length, step_period, status, message, warm_from, "
            "solves, iterations, solve_time_s, attempts_json, solution_json FROM speed_screen "
            "WHERE preset = ? AND params_fp = ? AND dv = ?", (preset, params_fp, dv))
        out: dict[tuple[int, str], ScreenRecord] = {}
        for (iv, pass_, speed, conv, peak, D, T, status, message, warm_from, solves, iters, t, att,
             sol) in cur.fetchall():
            solution = None if sol is None else tuple(float(x) for x in json.loads(sol))
            out[(int(iv), str(pass_))] = ScreenRecord(
                int(iv), float(speed), str(pass_), bool(conv), None if peak is None else float(peak),
                D, T, str(status), str(message), warm_from, int(solves), iters, t, list(json.loads(att)), solution)
        return out

    class _Tx:
        def __init__(self, conn: sqlite3.Connection) -> None:
            self.conn = conn

        def __enter__(self) -> None:
            self.conn.execute("BEGIN IMMEDIATE")

        def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                     tb: TracebackType | None) -> None:
            self.conn.execute("COMMIT" if exc_type is None else "ROLLBACK")

    def _transaction(self) -> ResultStore._Tx:
        return ResultStore._Tx(self._conn)

    # reading -----------------------------------------------------------------------------------
    @staticmethod
    def _where(key: StudyKey | None) -> tuple[str, tuple[Any, ...]]:
        if key is None:
            return "", ()
        return ("WHERE objective = ? AND preset = ? AND params_fp = ? AND dv = ? AND dD = ?",
                (key.objective, key.preset, key.params_fp, key.dv, key.dD))

    def states(self, key: StudyKey) -> dict[tuple[int, int], tuple[bool, int]]:
        """``{(iv, iD): (ok, attempts)}`` for every stored point of a study."""
        where, args = self._where(key)
        cur = self._conn.execute(f"SELECT iv, iD, ok, attempts FROM results {where}", args)
        return {(iv, iD): (bool(ok), int(n)) for iv, iD, ok, n in cur}

    def points_with_status(self, key: StudyKey, status: str) -> set[tuple[int, int]]:
        """The points of a study whose stored (failed) attempt has ``status``."""
        where, args = self._where(key)
        cur = self._conn.execute(f"SELECT iv, iD FROM results {where} AND ok = 0 AND status = ?", (*args, status))
        return {(int(iv), int(iD)) for iv, iD in cur}

    def gait_text(self, key: StudyKey, iv: int, iD: int) -> str | None:
        """The stored gait file text at a point, or ``None`` (not solved, or a failed attempt)."""
        where, args = self._where(key)
        row = self._conn.execute(f"SELECT gait_json FROM results {where} AND iv = ? AND iD = ? AND ok = 1",
                                 (*args, iv, iD)).fetchone()
        return None if row is None else str(row[0])

    def gait(self, key: StudyKey, iv: int, iD: int) -> Gait | None:
        """The solved gait at a point, parsed and validated; ``None`` where there is none (failed
        attempts are never returned as gaits)."""
        text = self.gait_text(key, iv, iD)
        return None if text is None else parse_gait_text(text, source=f"{self.path.name}[{iv},{iD}]")

    def results(self, key: StudyKey | None = None, *, ok: bool | None = None) -> list[GridRecord]:
        """Rows (without gait text), ordered by study and point; ``ok`` filters solved or failed."""
        where, args = self._where(key)
        if ok is not None:
            where = (where + " AND" if where else "WHERE") + " ok = ?"
            args = (*args, int(ok))
        cur = self._conn.execute(
            "SELECT objective, preset, params_fp, dv, dD, iv, iD, ok, status, message, speed, step_length, "
            "step_period, scot, j_coup, iterations, solve_time_s, max_defect, guess, warm_from, attempts, "
            f"hzd_consistent FROM results {where} ORDER BY objective, preset, params_fp, dv, dD, iv, iD", args)
        return [_record(StudyKey(*r[:5]), *r[5:]) for r in cur]

    def gaits(self, key: StudyKey) -> Iterator[tuple[int, int, Gait]]:
        """Every solved gait of a study, parsed and validated (failed attempts are skipped)."""
        where, args = self._where(key)
        cur = self._conn.execute(f"SELECT iv, iD, gait_json FROM results {where} AND ok = 1 ORDER BY iv, iD", args)
        for iv, iD, text in cur.fetchall():
            yield iv, iD, parse_gait_text(text, source=f"{self.path.name}[{iv},{iD}]")

    def params(self, params_fp: str) -> dict[str, float]:
        row = self._conn.execute("SELECT params_json FROM params WHERE params_fp = ?", (params_fp,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no parameter set with fingerprint {params_fp}")
        data = json.loads(row[0])
        return {str(k): float(v) for k, v in data.items()}

    def count(self, key: StudyKey | None = None) -> tuple[int, int]:
        """``(solved, failed)`` row counts (of one study, or of the whole store)."""
        where, args = self._where(key)
        row = self._conn.execute(f"SELECT COALESCE(SUM(ok), 0), COUNT(*) - COALESCE(SUM(ok), 0) FROM results {where}",
                                 args).fetchone()
        return int(row[0]), int(row[1])

    def integrity_check(self) -> str:
        return str(self._conn.execute("PRAGMA integrity_check").fetchone()[0])

    # export ------------------------------------------------------------------------------------
    def csv_text(self, key: StudyKey | None = None) -> str:
        """Every row as CSV (:data:`CSV_COLUMNS`; failed attempts have ``ok = 0`` and empty figures)."""
        return self._csv(key)[0]

    def _csv(self, key: StudyKey | None) -> tuple[str, int]:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        rows = self.results(key)
        for r in rows:
            o = r.result
            values = {"objective": r.key.objective, "preset": r.key.preset, "params_fp": r.key.params_fp,
                      "dv": r.key.dv, "dD": r.key.dD, "iv": r.iv, "iD": r.iD, "ok": int(r.ok), "status": o.status,
                      "speed": o.speed, "step_length": o.step_length, "step_period": _finite_or_none(o.step_period),
                      "scot": _finite_or_none(o.scot), "j_coup": _finite_or_none(o.j_coup),
                      "iterations": o.iterations, "solve_time_s": _finite_or_none(o.solve_time_s),
                      "max_defect": _finite_or_none(o.max_defect), "guess": o.guess, "warm_from": r.warm_from,
                      "attempts": r.attempts, "message": o.message}
            w.writerow(["" if values[c] is None else (repr(values[c]) if isinstance(values[c], float) else values[c])
                        for c in CSV_COLUMNS])
        return buf.getvalue(), len(rows)

    def export_csv(self, out: str | Path, key: StudyKey | None = None) -> int:
        """Write :meth:`csv_text` atomically to ``out``; returns the number of rows."""
        text, n = self._csv(key)
        atomic_write_text(out, text)
        return n
