"""An on-disk cache of derived arrays that are slow to make and never change for their inputs.

A rendered world's procedural textures (a second per demo world) and a renderer's undistortion
map (a quarter of a second per camera) are pure functions of a few numbers. :func:`cached_arrays`
keeps them in one ``.npz`` file per key under :func:`cache_dir`, so a second run loads in
milliseconds what the first one computed. A key is everything the result depends on, the
library versions and a fingerprint of the function's code included, so a changed input or
changed code simply misses.

The cache is only ever a shortcut: an unwritable or missing folder, a damaged or foreign file,
a full disk all fall back to computing (a damaged file is overwritten). Files are written to a
temporary sibling and renamed, so concurrent processes (campaign workers) never read half a
file. The folder is kept under :data:`MAX_BYTES`, oldest files first.

Where: ``$QUADAVOID_CACHE_DIR``; else ``$XDG_CACHE_HOME/quadavoid``; else
``~/.cache/quadavoid``. ``QUADAVOID_CACHE_DIR=""`` turns the cache off.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import CodeType, FunctionType
from typing import Any

import numpy as np

ENV = "QUADAVOID_CACHE_DIR"
MAX_BYTES = 512 * 2**20  # the folder's size bound; the oldest files go first


def cache_dir() -> Path | None:
    """The cache folder (not created here), or None when ``$QUADAVOID_CACHE_DIR`` is empty."""
    env = os.environ.get(ENV)
    if env is not None:
        return Path(env) if env else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "quadavoid"


def code_fingerprint(*functions: FunctionType) -> str:
    """A digest of the functions' bytecode, constants and names (nested code included): it
    changes when their code does."""
    h = hashlib.sha256()

    def add(code: CodeType) -> None:
        h.update(code.co_code)
        h.update(repr(code.co_names).encode())
        for c in code.co_consts:
            if isinstance(c, CodeType):
                add(c)
            else:
                h.update(repr(c).encode())

    for f in functions:
        add(f.__code__)
    return h.hexdigest()[:16]


def cached_arrays(
    kind: str, key: dict[str, Any], compute: Callable[[], dict[str, np.ndarray]]
) -> dict[str, np.ndarray]:
    """``compute()`` (named arrays), or what an earlier call with the same ``kind`` and ``key``
    (JSON-able) stored. The versions of numpy and OpenCV are part of every key."""
    folder = cache_dir()
    if folder is None:
        return compute()
    import cv2

    full = {"kind": kind, "numpy": np.__version__, "cv2": cv2.__version__, **key}
    digest = hashlib.sha256(json.dumps(full, sort_keys=True).encode()).hexdigest()[:32]
    path = folder / f"{kind}-{digest}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            return {name: z[name] for name in z.files}
    except Exception:  # absent, unreadable or damaged: a miss
        pass
    arrays = compute()
    _store(folder, path, arrays)
    return arrays


def _store(folder: Path, path: Path, arrays: dict[str, np.ndarray]) -> None:
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.stem}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
        tmp = None
        _prune(folder)
    except OSError:  # read-only, full, gone: the cache only saves time
        pass
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def _prune(folder: Path) -> None:
    """Delete the oldest cache files until the folder holds at most :data:`MAX_BYTES`."""
    files = []
    for p in folder.glob("*.npz"):
        try:
            st = p.stat()
        except OSError:
            continue
        files.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in files)
    for _, size, p in sorted(files):
        if total <= MAX_BYTES:
            break
        try:
            p.unlink()
            total -= size
        except OSError:
            pass
