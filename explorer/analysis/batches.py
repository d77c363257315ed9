"""A resumable store of study batches: the result of each batch of trials (one gait, one noise level, ...)
kept in SQLite under the batch's full description, so that an interrupted study run again redoes only the
batches it had not finished.

One row per batch, written in one transaction (WAL journal): a run killed at any point leaves every
finished batch intact and no half-written one. The key is the canonical JSON of everything the result
depends on (study, gait content hash, noise level, seeds, trial count, step budget, tolerances, format
version); a stored value that no longer parses is reported and recomputed, never used. Values are JSON
(nothing is unpickled).
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from pathlib import Path
from types import TracebackType
from typing import Any

__all__ = ["BatchStore", "gait_digest", "FORMAT"]

FORMAT = 1  # bump when a stored batch result changes meaning


def gait_digest(gait_json: dict[str, Any]) -> str:
    """SHA-256 of a gait's canonical JSON: a batch is reused only for the very same gait."""
    return hashlib.sha256(json.dumps(gait_json, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


class BatchStore:
    """``get(key)`` / ``put(key, value)`` of JSON batch results in the SQLite file ``path``."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.exists() and self.path.is_dir():
            raise ValueError(f"{self.path} is a directory: give a file name for the study store")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._db = sqlite3.connect(str(self.path), timeout=30.0)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("CREATE TABLE IF NOT EXISTS batches (key TEXT PRIMARY KEY, value TEXT NOT NULL, "
                             "created REAL NOT NULL)")
            self._db.commit()
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"{self.path} is not a study store ({exc}): give a new file name, or remove the "
                             "file to start afresh") from None
        self.recomputed = 0  # stored values that did not parse

    @staticmethod
    def _key(key: dict[str, Any]) -> str:
        return json.dumps({**key, "format": FORMAT}, sort_keys=True, separators=(",", ":"))

    def get(self, key: dict[str, Any]) -> dict[str, Any] | None:
        row = self._db.execute("SELECT value FROM batches WHERE key = ?", (self._key(key),)).fetchone()
        if row is None:
            return None
        try:
            value = json.loads(row[0])
        except (TypeError, ValueError):
            value = None
        if not isinstance(value, dict):
            self.recomputed += 1
            return None
        return value

    def put(self, key: dict[str, Any], value: dict[str, Any]) -> None:
        text = json.dumps(value, sort_keys=True, allow_nan=False)
        with self._db:  # one transaction
            self._db.execute("INSERT OR REPLACE INTO batches (key, value, created) VALUES (?, ?, ?)",
                             (self._key(key), text, time.time()))

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM batches").fetchone()[0])

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> BatchStore:
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
