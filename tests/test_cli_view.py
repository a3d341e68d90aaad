"""``quadavoid view``: bad recordings refused in one line, the web viewer served on 127.0.0.1."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
from typer.testing import CliRunner

from quadavoid.cli import app

runner = CliRunner()


def run(*args, env=None):
    return runner.invoke(app, ["view", *map(str, args)], env=env)


def one_line_error(result, fragment):
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], result.stderr


@pytest.fixture
def recording(tmp_path):
    import rerun as rr

    path = tmp_path / "points.rrd"
    rec = rr.RecordingStream("quadavoid_test")
    rec.save(path)
    rec.log("world/points", rr.Points3D(np.random.default_rng(0).normal(size=(50, 3))))
    rec.flush()
    rec.disconnect()
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening_addresses(port: int) -> set[str]:
    """Local addresses listening on ``port`` (IPv4 and IPv6), from /proc/net/tcp*."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(FileNotFoundError), open(table) as fh:
            for line in fh.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                addr, hexport = local.split(":")
                if state == "0A" and int(hexport, 16) == port:  # 0A = LISTEN
                    found.add(addr)
    return found


def test_missing_and_foreign_files_are_refused(tmp_path):
    one_line_error(run(tmp_path / "nope.rrd", "--web"), "no recording")
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"not a recording at all")
    one_line_error(run(junk, "--web"), "not a rerun recording")


def test_native_viewer_without_a_display_points_to_web(recording, monkeypatch):
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux's")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    one_line_error(run(recording), "use --web")


def test_busy_port_is_refused(recording):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        one_line_error(run(recording, "--web", "--port", port), "choose another --port")
    one_line_error(run(recording, "--web", "--port", 0), "--port must be")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp")
def test_web_viewer_serves_on_localhost_only(recording, tmp_path):
    port, grpc_port = _free_port(), _free_port()
    env = {**os.environ, "HOME": str(tmp_path)}  # rerun writes its config under $HOME
    env.pop("DISPLAY", None)
    cmd = [sys.executable, "-m", "quadavoid.cli", "view", str(recording), "--web"]
    cmd += ["--port", str(port), "--grpc-port", str(grpc_port)]
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        page = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as resp:
                    page = resp.read().decode("utf-8", "replace")
                break
            except OSError:
                time.sleep(0.3)
        assert page is not None, proc.stderr.read().decode() if proc.poll() is not None else ""
        assert "rerun" in page.lower()
        # both servers on the loopback address only (0100007F is 127.0.0.1 in /proc's order)
        assert _listening_addresses(port) == {"0100007F"}
        assert _listening_addresses(grpc_port) == {"0100007F"}
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert f"http://127.0.0.1:{port}" in proc.stderr.read().decode()
