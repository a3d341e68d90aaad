"""``quadavoid view``: a recording in rerun's viewer (the binary that ships in rerun-sdk).

The web viewer's page alone opens rerun's welcome screen; the address that loads the recording
carries the data server in its ``url`` query (:func:`recording_url`). The viewer runs as a child
process; SIGINT and SIGTERM are forwarded to it and waited for, so nothing is left listening.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import urllib.parse
from dataclasses import dataclass
from pathlib import Path

from quadavoid.errors import InputError, OptionsError


@dataclass(frozen=True)
class ViewOptions:
    recording: Path  # a .rrd written by reconstruct --rerun or fly --rerun
    web: bool = False  # serve the web viewer instead of opening a window
    bind: str = "127.0.0.1"  # address the web viewer and its data server listen on
    port: int = 9090  # HTTP port of the web viewer
    grpc_port: int = 9876  # port of the data server the web viewer reads from

    def __post_init__(self) -> None:
        for name in ("port", "grpc_port"):
            p = getattr(self, name)
            if not 0 < p < 65536:
                raise OptionsError(name, f"must be a port number in 1..65535, got {p}")
        if self.port == self.grpc_port:
            raise OptionsError("grpc_port", f"must differ from port ({self.port})")


def viewer_argv(exe: Path, options: ViewOptions) -> list[str]:
    """The rerun CLI call (its servers bound to ``options.bind`` only)."""
    if not options.web:
        return [str(exe), str(options.recording)]
    return [
        str(exe),
        "--web-viewer",
        "--bind",
        options.bind,
        "--web-viewer-port",
        str(options.port),
        "--port",
        str(options.grpc_port),
        str(options.recording),
    ]


def _host(bind: str) -> str:
    return f"[{bind}]" if ":" in bind else bind


def recording_url(options: ViewOptions) -> str:
    """The web viewer's address that opens the served recording (not the welcome page)."""
    host = _host(options.bind)
    data = f"rerun+http://{host}:{options.grpc_port}/proxy"
    return f"http://{host}:{options.port}/?url={urllib.parse.quote(data, safe='')}"


def check_recording(path: Path) -> None:
    if not path.is_file():
        raise InputError(f"no recording at {path}")
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if not magic.startswith(b"RRF"):  # rerun's file header: RRF0, RRF1, RRF2, …
        raise InputError(f"{path} is not a rerun recording (.rrd): it has no RRF header")


def check_port_free(bind: str, port: int, field: str) -> None:
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    with socket.socket(family) as sock:
        try:
            sock.bind((bind, port))
        except OSError as exc:
            raise OptionsError(field, f"cannot listen on {bind}:{port} ({exc.strerror})") from None


def prepare(options: ViewOptions) -> list[str]:
    """Check everything that can fail before the viewer starts; return its command line."""
    from quadavoid.deps import rerun_viewer_binary

    check_recording(options.recording)
    exe = rerun_viewer_binary()
    if options.web:
        check_port_free(options.bind, options.port, "port")
        check_port_free(options.bind, options.grpc_port, "grpc_port")
    elif sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise OptionsError(
            "web", "is needed: there is no display for the native viewer (DISPLAY unset)"
        )
    return viewer_argv(exe, options)


def run_viewer(argv: list[str]) -> int:
    """Run the viewer until it exits; Ctrl-C or SIGTERM stop it and are waited for."""
    child = subprocess.Popen(argv, stdin=subprocess.DEVNULL)

    def forward(signum: int, frame: object) -> None:
        child.send_signal(signum)

    old = signal.signal(signal.SIGTERM, forward)
    try:
        while True:
            try:
                code = child.wait()
                return 128 - code if code < 0 else code  # killed by a signal: 128 + signum
            except KeyboardInterrupt:
                child.send_signal(signal.SIGINT)
                try:
                    child.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    child.kill()
                return 130
    finally:
        signal.signal(signal.SIGTERM, old)
        if child.poll() is None:
            child.kill()
            child.wait()
