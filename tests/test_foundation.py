"""Package-level contracts: cheap import, atomic outputs, clear dependency errors."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from quadavoid import deps
from quadavoid.errors import DependencyError, OutputExistsError
from quadavoid.fileio import atomic_path, write_text_atomic

HEAVY = ("open3d", "pycolmap", "rerun", "matplotlib", "skfuzzy", "numba")


def test_cli_import_does_not_load_heavy_libraries():
    # `quadavoid --help` must stay fast: the CLI module may not import these at load time.
    code = f"import sys, quadavoid.cli; print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_command_end_freezes_the_heap_so_shutdown_does_not_collect_it():
    # After a command the interpreter's last collections would traverse every object the
    # command's libraries made; gc.freeze() moves them out of the collector's reach.
    code = (
        "import atexit, gc, quadavoid.cli as cli; "
        "atexit.register(lambda: print('frozen', gc.get_freeze_count() > 0)); "
        "cli.main(['--version'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["frozen", "True"]


def test_help_lists_commands_and_exits_zero():
    out = subprocess.run(
        [sys.executable, "-m", "quadavoid.cli", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "calibrate" in out.stdout


def test_atomic_write_never_clobbers_and_leaves_no_temp(tmp_path):
    target = tmp_path / "out.txt"
    write_text_atomic(target, "one", force=False)
    with pytest.raises(OutputExistsError):
        write_text_atomic(target, "two", force=False)
    with pytest.raises(RuntimeError), atomic_path(target, force=True) as tmp:
        tmp.write_text("half-written")
        raise RuntimeError("writer failed")
    assert target.read_text() == "one"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_atomic_output_gets_ordinary_permissions(tmp_path):
    import os

    target = write_text_atomic(tmp_path / "out.txt", "x", force=False)
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask


def test_open3d_missing_libusb_names_the_fix(monkeypatch):
    real = importlib.import_module

    def fake(name, *args):
        if name == "open3d":
            raise ImportError(
                "libusb-1.0.so.0: cannot open shared object file: No such file or directory"
            )
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", fake)
    with pytest.raises(DependencyError, match=r"apt-get install -y libusb-1\.0-0"):
        deps.import_open3d()


def test_open3d_imports_on_this_machine():
    o3d = deps.import_open3d()
    assert hasattr(o3d, "geometry")
