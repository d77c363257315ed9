"""Files in and out: atomic writes, checks of an output path before any work, bounded reads.

Writes: a temporary file in the target's directory, fsync, then a rename, so a reader never sees
half a file and an interrupted write leaves the old one; an error names the target, not the
temporary file.

Outputs are checked before a command computes anything (:func:`check_output_file`,
:func:`check_output_dir`): the format by the file name's extension where there is a choice, that
the path is not a directory (or, for a directory, not a file), and that its folder exists and can
be written. One rule for every output: the file or directory named is created, the folders above
it never are (a typing error in a folder name is refused, not silently created).

Reads (:func:`read_regular_file`): regular files only (a FIFO, ``/dev/zero`` or a directory is
refused without blocking), never more than a stated number of bytes, whatever ``stat`` says.

(``derivations.cache.atomic_write`` does the same for the derivations package, which must not import
explorer.)
"""

from __future__ import annotations

import errno
import io
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["FIGURE_FORMATS", "InputFileError", "OutputError", "atomic_write_bytes", "atomic_write_text",
           "check_output_dir", "check_output_file", "read_regular_file", "save_figure"]

FIGURE_FORMATS = ("png", "svg", "pdf")


class OutputError(ValueError):
    """An output path that cannot be written; the message names the option, the path and what to do."""


class InputFileError(ValueError):
    """A file that cannot be read as input; the message names the path and the reason."""


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically, as an ordinary file (mode 0644; mkstemp would give 0600)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), 0o644)
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as exc:  # name the user's path, not the hidden temporary file
        Path(tmp).unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(target)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def save_figure(fig: Any, path: str | os.PathLike[str]) -> None:
    """Save a matplotlib figure atomically, in the format of the path's suffix (PNG, SVG, PDF)."""
    buf = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    if fmt not in FIGURE_FORMATS:
        raise OutputError(f"{path}: a figure is written as {', '.join(FIGURE_FORMATS)}, not {fmt!r}")
    fig.savefig(buf, format=fmt)
    atomic_write_bytes(path, buf.getvalue())


def _folder_ok(folder: Path, shown: str) -> None:
    if not folder.is_dir():
        what = "is not a directory" if folder.exists() else "does not exist"
        raise OutputError(f"{shown}: the folder {folder} {what}; create it first (mkdir -p {folder}) or "
                          "choose another path")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{shown}: cannot write into the folder {folder} (permission denied); choose another path")


def check_output_file(path: str | os.PathLike[str], option: str, *,
                      formats: tuple[str, ...] | None = None) -> Path:
    """Check, before any work, that a file can be written at ``path`` (``option`` names it in messages):
    with ``formats``, its extension is one of them; it is not a directory; its folder exists and is
    writable. Raises :class:`OutputError`; returns the path."""
    p = Path(path)
    shown = f"{option} {os.fspath(path)}"
    if p.is_dir():
        raise OutputError(f"{shown} is a directory; give a file name")
    if formats is not None:
        fmt = p.suffix.lstrip(".").lower()
        if fmt not in formats:
            got = f"extension {p.suffix!r}" if fmt else "no extension"
            names = ", ".join("." + f for f in formats)
            raise OutputError(f"{shown}: {got}; the file name must end in "
                              f"{'one of ' + names if len(formats) > 1 else names} (the format is taken from it)")
    if p.exists() and not p.is_file():
        raise OutputError(f"{shown} exists and is not a regular file")
    _folder_ok(p.parent, shown)
    return p


def check_output_dir(path: str | os.PathLike[str], option: str) -> Path:
    """Check, before any work, that files can be written into the directory ``path``: it is a writable
    directory, or it does not exist yet and its folder does (it is created, the folders above it are not).
    Raises :class:`OutputError`; returns the path."""
    p = Path(path)
    shown = f"{option} {os.fspath(path)}"
    if p.exists():
        if not p.is_dir():
            raise OutputError(f"{shown} exists and is not a directory")
        _folder_ok(p, shown)
    else:
        _folder_ok(p.parent, shown)
    return p


def read_regular_file(path: str | os.PathLike[str], limit: int, *, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them; raises :class:`InputFileError`
    for anything else (a missing file, a directory, a FIFO or device, a file larger than ``limit``)."""
    shown = os.fspath(path)
    try:  # O_NONBLOCK: a FIFO opens at once instead of waiting for a writer (and is then refused)
        fd = os.open(shown, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        reason = "no such file" if exc.errno == errno.ENOENT else (exc.strerror or str(exc))
        raise InputFileError(f"cannot read {what} {shown}: {reason}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(mode)
                    else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file")
            raise InputFileError(f"cannot read {what} {shown}: it is {kind}; give a regular file")
        chunks: list[bytes] = []
        size = 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise InputFileError(f"{what} {shown} is larger than the limit of {limit:,} bytes")
        return b"".join(chunks)
    except OSError as exc:
        raise InputFileError(f"cannot read {what} {shown}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
