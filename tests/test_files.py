"""Atomic writes: the new content or the old one, never half a file, never a leftover temporary."""

from __future__ import annotations

import os
import stat

import pytest

from explorer.files import atomic_write_bytes, atomic_write_text, save_figure


def test_text_is_written_whole_as_an_ordinary_file(tmp_path):
    target = tmp_path / "sub" / "a.json"
    atomic_write_text(target, "héllo\n")
    assert target.read_text(encoding="utf-8") == "héllo\n"
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o644
    assert os.listdir(target.parent) == ["a.json"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "fig.png"
    atomic_write_bytes(target, b"old")

    class Broken:
        def savefig(self, buf, format):  # noqa: A002 (matplotlib's keyword)
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        save_figure(Broken(), target)
    with pytest.raises(TypeError):  # fails inside the temporary file's write
        atomic_write_bytes(target, "not bytes")  # type: ignore[arg-type]
    assert target.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["fig.png"]


def test_figures_take_their_format_from_the_suffix(tmp_path):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    save_figure(fig, tmp_path / "f.svg")
    save_figure(fig, tmp_path / "f.png")
    plt.close(fig)
    assert (tmp_path / "f.svg").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
