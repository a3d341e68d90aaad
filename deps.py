"""Imports of the heavy optional libraries, each turned into a clear error when it fails.

The CLI imports these only inside the commands that need them, so ``quadavoid --help`` stays
fast. A failed import raises :class:`~quadavoid.errors.DependencyError` naming the fix instead of
surfacing a loader traceback.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

from quadavoid.errors import DependencyError


def import_open3d() -> ModuleType:
    """Import open3d, explaining the missing system library that is the usual cause of failure."""
    try:
        return importlib.import_module("open3d")
    except ImportError as exc:
        if "libusb" in str(exc):
            raise DependencyError(
                "open3d needs the system library libusb-1.0.so.0: install it with "
                "'apt-get install -y libusb-1.0-0' (Debian/Ubuntu)"
            ) from exc
        raise DependencyError(
            f"open3d failed to import ({exc}); reinstall it with 'pip install open3d-cpu'"
        ) from exc


def import_pycolmap(min_log_level: int = 2) -> ModuleType:
    """Import pycolmap with its glog output silenced below ``min_log_level`` (2 = errors only).

    pycolmap otherwise writes every RANSAC and estimator message to stderr, which would
    interleave with the CLI's own output.
    """
    try:
        pycolmap = importlib.import_module("pycolmap")
    except ImportError as exc:
        raise DependencyError(
            f"pycolmap failed to import ({exc}); reinstall it with 'pip install pycolmap'"
        ) from exc
    pycolmap.logging.minloglevel = min_log_level
    return pycolmap


def import_rerun() -> ModuleType:
    """Import the rerun SDK."""
    try:
        return importlib.import_module("rerun")
    except ImportError as exc:
        raise DependencyError(
            f"rerun-sdk failed to import ({exc}); reinstall it with 'pip install rerun-sdk'"
        ) from exc


def rerun_viewer_binary() -> Path:
    """The rerun viewer executable that ships inside the rerun-sdk wheel (its ``rerun`` CLI)."""
    try:
        module = importlib.import_module("rerun_cli")
    except ImportError as exc:
        raise DependencyError(
            f"the rerun viewer is missing ({exc}); reinstall it with 'pip install rerun-sdk'"
        ) from exc
    exe = Path(module.__file__).parent / (
        "rerun.exe" if sys.platform.startswith("win") else "rerun"
    )
    if not exe.is_file():
        raise DependencyError(
            f"the rerun viewer binary {exe} is missing; reinstall it with 'pip install rerun-sdk'"
        )
    return exe
