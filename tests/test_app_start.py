"""The explorer's start-up output: one address, printed once."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_serve_prints_one_address(tmp_path):
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COUPLING_EXPLORER_CACHE": os.environ.get(
        "COUPLING_EXPLORER_CACHE", str(tmp_path))}
    proc = subprocess.Popen([sys.executable, "-m", "explorer", "serve", "--no-browser", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path)
    lines: list[str] = []
    try:
        deadline = time.monotonic() + 120
        assert proc.stdout is not None
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if "running at" in line:  # the explorer's own line: the server is up
                break
        with socket.create_connection(("127.0.0.1", port), timeout=10):
            pass  # the server answers at the printed address
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            out, _ = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
    text = "".join(lines) + (out or "")
    addresses = re.findall(r"(?:https?|wss?)://[^\s)]+", text)
    assert addresses == [f"http://127.0.0.1:{port}"], text
    assert sum(f":{port}" in line for line in text.splitlines()) == 1, text


def test_the_compile_notice_says_when_it_takes_longer_than_it_estimated(monkeypatch):
    """On a first start at a load of 10-13 the page said "about 390 s" with 900 s gone; past its estimate the
    notice says that it takes longer, and why, with the seconds so far."""
    from explorer.app import warmup

    monkeypatch.setattr(warmup, "_load", lambda: (12.0, 2))
    assert warmup.expected_compile_s() == warmup.FIRST_COMPILE_S * 6
    assert warmup.expected_compile(10.0) == "about 360 s at this machine's load (12.0 on 2 cores)"
    ready = warmup.Readiness()
    ready.compiling = True
    ready._t0 = time.monotonic() - 900
    text = ready.preparing() or ""
    assert "taking longer than the 360 s expected at this machine's load (12.0 on 2 cores)" in text, text
    assert "900 s so far" in text and "about 360 s" not in text, text
    monkeypatch.setattr(warmup, "_load", lambda: (0.5, 2))
    assert warmup.expected_compile(5.0) == f"about {warmup.FIRST_COMPILE_S} s"
