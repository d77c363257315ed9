"""The gaits a session can choose from: the built-in gait files, the passive teaching gait, and the
session's own (optimised in the page, or uploaded). Built-in gaits are loaded once per process."""

from __future__ import annotations

import threading
from functools import lru_cache

from ..gait import Gait, GaitError, builtin_gaits, load_gait, parse_gait_text

__all__ = ["GaitCatalog", "PASSIVE_SLOPE", "MAX_UPLOAD_BYTES", "shared_gait"]

PASSIVE_SLOPE = 0.05  # rad: the downhill slope of the passive teaching gait
PASSIVE_NAME = f"passive-{PASSIVE_SLOPE:g}"
MAX_UPLOAD_BYTES = 5_000_000

_lock = threading.Lock()


@lru_cache(maxsize=64)
def _shared(name: str) -> Gait:
    if name == PASSIVE_NAME:
        from ..passive import passive_gait

        return passive_gait(PASSIVE_SLOPE)
    return load_gait(name)


def shared_gait(name: str) -> Gait:
    """A built-in gait (or the passive teaching gait), computed or read once per process."""
    with _lock:
        return _shared(name)


class GaitCatalog:
    """Names to gaits for one session; built-in names first, then the session's own."""

    def __init__(self) -> None:
        self._own: dict[str, Gait] = {}

    def names(self) -> list[str]:
        """The SCOT-optimal built-in gait first (the session's default), the other built-ins, the
        passive teaching gait, then the session's own."""
        shipped = sorted(builtin_gaits(), key=lambda n: (not n.startswith("scot-"), n))
        return [*shipped, PASSIVE_NAME, *self._own]

    def by_objective(self, objective: str) -> str | None:
        """The first built-in gait optimised for ``objective`` (``"max-coupling"``, ``"min-coupling"``,
        ``"scot"``), or ``None``."""
        for name in builtin_gaits():
            if shared_gait(name).objective.get("name") == objective:
                return name
        return None

    def get(self, name: str) -> Gait:
        if name in self._own:
            return self._own[name]
        if name in self.names():
            return shared_gait(name)
        raise GaitError(f"no gait named {name!r}")

    def add(self, gait: Gait, origin: str = "optimised") -> str:
        """Add a session gait, named with its origin (``scot-0.5 (optimised)``: not to be mistaken for a
        built-in SCOT gait); a clashing name gets a number (``(optimised 2)``). Returns the name used."""
        name, k = f"{gait.name} ({origin})", 2
        while name in self.names():
            name, k = f"{gait.name} ({origin} {k})", k + 1
        if name != gait.name:
            from dataclasses import replace

            gait = replace(gait, name=name)
        self._own[name] = gait
        return name

    def add_upload(self, filename: str, content: bytes) -> str:
        """Validate an uploaded gait file and add it; :class:`GaitError` says why a file is refused."""
        if len(content) > MAX_UPLOAD_BYTES:
            raise GaitError(f"{filename}: {len(content)} bytes is too large (limit {MAX_UPLOAD_BYTES})")
        try:
            text = content.decode("utf-8")
        except UnicodeDecodeError:
            raise GaitError(f"{filename}: not a UTF-8 text file") from None
        gait = parse_gait_text(text, source=filename or "upload")
        if gait.model != "two-link":
            raise GaitError(f"{filename}: the app walks the two-link model, this gait is for {gait.model!r}")
        return self.add(gait, "uploaded")
