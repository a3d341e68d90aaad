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


def _free_ports(n: int) -> list[int]:
    """``n`` distinct ports the kernel had free a moment ago: bound together on port 0 (so they
    cannot coincide), read back, released. Another process may still take one before the viewer
    binds it; the caller retries with fresh ports when the viewer refuses a busy one."""
    with contextlib.ExitStack() as stack:
        socks = [stack.enter_context(socket.socket()) for _ in range(n)]
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]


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
    one_line_error(run(recording), "--web is needed")


def test_busy_port_is_refused(recording):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        one_line_error(run(recording, "--web", "--port", port), "--port cannot listen on")
    one_line_error(run(recording, "--web", "--port", 0), "--port must be")


# Generous on purpose: the viewer may take long to start on a loaded machine. The test polls
# for readiness and ends as soon as both servers listen; this bound only stops a hung viewer
# from hanging the suite.
START_TIMEOUT_S = 300.0


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _serve(recording, tmp_path, attempt):
    """Start ``quadavoid view --web`` on fresh ports; return (proc, port, grpc_port, log)."""
    port, grpc_port = _free_ports(2)
    env = {**os.environ, "HOME": str(tmp_path)}  # rerun writes its config under $HOME
    env.pop("DISPLAY", None)
    cmd = [sys.executable, "-m", "quadavoid.cli", "view", str(recording), "--web"]
    cmd += ["--port", str(port), "--grpc-port", str(grpc_port)]
    log = tmp_path / f"view-{attempt}.log"
    with open(log, "wb") as err:  # a file, not a pipe: a chatty viewer cannot block on it
        proc = subprocess.Popen(
            cmd, env=env, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True
        )
    return proc, port, grpc_port, log


def _page(port: int) -> str | None:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as resp:
            return resp.read().decode("utf-8", "replace")
    except OSError:
        return None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp")
def test_web_viewer_serves_on_localhost_only(recording, tmp_path):
    for attempt in range(5):
        proc, port, grpc_port, log = _serve(recording, tmp_path, attempt)
        try:
            page = None
            started = time.monotonic()
            while proc.poll() is None and time.monotonic() - started < START_TIMEOUT_S:
                page = _page(port)
                if page is not None and _listening_addresses(grpc_port):
                    break
                time.sleep(0.2)
            else:
                page = None
        finally:
            if page is None:
                _stop(proc)
        if page is not None:
            break
        text = log.read_text(errors="replace")
        if "choose another" not in text and "in use" not in text.lower():
            pytest.fail(f"the web viewer did not come up (exit {proc.returncode}):\n{text}")
        # Another process took one of the ports between our probe and the viewer: fresh ports.
    else:
        pytest.fail("every attempt found its ports taken")
    try:
        assert "rerun" in page.lower()
        # both servers on the loopback address only (0100007F is 127.0.0.1 in /proc's order)
        assert _listening_addresses(port) == {"0100007F"}
        assert _listening_addresses(grpc_port) == {"0100007F"}
    finally:
        _stop(proc)
    assert f"http://127.0.0.1:{port}" in log.read_text(errors="replace")
