"""On-disk cache of derivations and generated code, keyed by the model's fingerprint.

The cache lives in ``$COUPLING_EXPLORER_CACHE`` or the user cache directory
(``~/.cache/coupling-explorer``). Entries are JSON (see :mod:`.serialize`), written atomically
(temporary file, then rename), so an interrupted write never leaves a corrupt entry; an entry that
fails to load is ignored and recomputed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import sympy as sp

from .coupling import Coupling
from .derivation import Derivation
from .frame import Frame
from .impact import ContactDynamics
from .lagrange import Mechanics
from .model import PlanarModel
from .serialize import ExpressionTable, FormatError

__all__ = ["cache_dir", "load_derivation", "store_derivation", "cached_text", "atomic_write",
           "CACHE_VERSION"]

CACHE_VERSION = "1"
_CLASSES: dict[str, type] = {"Mechanics": Mechanics, "Frame": Frame, "Coupling": Coupling,
                             "ContactDynamics": ContactDynamics}


def cache_dir() -> Path:
    root = os.environ.get("COUPLING_EXPLORER_CACHE")
    if root:
        return Path(root)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "coupling-explorer"


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (same-directory temporary file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


_CODE_HASHES: dict[bool, str] = {}


def code_hash(*, back_ends: bool = True) -> str:
    """A hash of the derivation code itself, so that a change of the code invalidates the cache.

    ``back_ends=False`` leaves out ``codegen/`` (the code printers): a derivation does not depend on them,
    so editing a printer keeps the cached derivations (minutes of SymPy for the five-link models) and
    invalidates only the generated code."""
    if back_ends not in _CODE_HASHES:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root)
            if rel.parts[0] == "walkthrough" or rel.as_posix() == "regenerate.py":
                continue  # they read derivations but do not change them
            if rel.parts[0] == "codegen" and not back_ends:
                continue
            h.update(rel.as_posix().encode())
            h.update(path.read_bytes())
        _CODE_HASHES[back_ends] = h.hexdigest()[:12]
    return _CODE_HASHES[back_ends]


def _entry(model: PlanarModel, kind: str) -> Path:
    back_ends = kind != "derivation.json"  # generated code and text depend on the printers too
    return cache_dir() / f"{model.name}-{model.fingerprint()}-{code_hash(back_ends=back_ends)}-v{CACHE_VERSION}-{kind}"


def _encode(value: Any, table: ExpressionTable) -> Any:
    if isinstance(value, sp.MatrixBase):
        return {"m": [value.rows, value.cols, [table.add(e) for e in value]]}
    if isinstance(value, sp.Basic):
        return {"e": table.add(value)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        name = type(value).__name__
        if name not in _CLASSES:
            raise FormatError(f"cannot store a {name}")
        return {"dc": name, "f": {f.name: _encode(getattr(value, f.name), table)
                                  for f in dataclasses.fields(value)}}
    if isinstance(value, (list, tuple)):
        return [_encode(v, table) for v in value]
    if isinstance(value, str):
        return {"s": value}
    if value is None:
        return None
    raise FormatError(f"cannot store a {type(value).__name__}")


def _decode(value: Any, nodes: list[sp.Basic]) -> Any:
    if value is None:
        return None
    if isinstance(value, list):
        return [_decode(v, nodes) for v in value]
    if not isinstance(value, dict):
        raise FormatError("malformed cache entry")
    if "m" in value:
        rows, cols, ids = value["m"]
        return sp.Matrix(rows, cols, [nodes[i] for i in ids])
    if "e" in value:
        return nodes[value["e"]]
    if "s" in value:
        return str(value["s"])
    if "dc" in value:
        cls = _CLASSES.get(value["dc"])
        if cls is None:
            raise FormatError(f"unknown class {value['dc']!r} in cache entry")
        fields = {k: _decode(v, nodes) for k, v in value["f"].items()}
        if cls is Mechanics:
            fields["body_velocities"] = [tuple(x) for x in fields["body_velocities"]]
        return cls(**fields)
    raise FormatError("malformed cache entry")


def store_derivation(d: Derivation) -> None:
    table = ExpressionTable()
    body = {"mech": _encode(d.mech, table), "gamma2": _encode(d.gamma2, table),
            "frame": _encode(d.frame, table), "coupling": _encode(d.coupling, table),
            "contact": _encode(d.contact, table)}
    doc = {"format": "coupling-explorer derivation cache", "version": CACHE_VERSION,
           "model": d.model.name, "fingerprint": d.model.fingerprint(), "nodes": table.nodes,
           "body": body}
    atomic_write(_entry(d.model, "derivation.json"), json.dumps(doc, separators=(",", ":")))


def load_derivation(model: PlanarModel) -> Derivation | None:
    """The cached derivation of ``model``, or ``None`` if absent or unreadable."""
    path = _entry(model, "derivation.json")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("fingerprint") != model.fingerprint() or doc.get("version") != CACHE_VERSION:
            return None
        nodes = ExpressionTable.load(doc["nodes"])
        b = doc["body"]
        return Derivation(model, _decode(b["mech"], nodes), _decode(b["gamma2"], nodes),
                          _decode(b["frame"], nodes), _decode(b["coupling"], nodes),
                          _decode(b["contact"], nodes))
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None


def cached_text(model: PlanarModel, kind: str, make: Callable[[], str]) -> str:
    """Text (generated code, a walkthrough) cached under ``kind`` for ``model``."""
    path = _entry(model, kind)
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        pass
    text = make()
    try:
        atomic_write(path, text)
    except OSError:
        pass  # a read-only cache is not an error; the text is still returned
    return text
