"""quadavoid.jit: numba's on-disk cache is used where it can be, and never stops a run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

KERNEL = """
import sys
import numba
from quadavoid.jit import cached, njit

def twice_plus_one(x):
    return 2.0 * x + 1.0

if sys.argv[1] == "plain":
    f = numba.njit(cache=True)(twice_plus_one)
else:
    f = njit(error_model="numpy")(twice_plus_one)
print(f(20.0), cached(f), len(f.stats.cache_hits))
"""


def _run(tmp_path: Path, mode: str, cache_dir: Path | None) -> subprocess.CompletedProcess[str]:
    script = tmp_path / "kernel.py"
    script.write_text(KERNEL)
    env = dict(os.environ)
    # The only place numba may cache is NUMBA_CACHE_DIR (never beside the script).
    env["NUMBA_CACHE_LOCATOR_CLASSES"] = "UserProvidedCacheLocator"
    env.pop("NUMBA_CACHE_DIR", None)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    return subprocess.run(
        [sys.executable, str(script), mode], capture_output=True, text=True, env=env, timeout=120
    )


def test_no_writable_cache_location_compiles_instead(tmp_path):
    # numba's own decorator refuses to import the module then (the case being guarded).
    plain = _run(tmp_path, "plain", None)
    assert plain.returncode != 0 and "no locator available" in plain.stderr
    ours = _run(tmp_path, "ours", None)
    assert ours.returncode == 0, ours.stderr
    assert ours.stdout.split() == ["41.0", "False", "0"]  # 2·20 + 1, compiled, not cached


@pytest.mark.slow
def test_damaged_cache_files_are_a_miss_and_are_rewritten(tmp_path):
    cache = tmp_path / "cache"
    first = _run(tmp_path, "ours", cache)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split() == ["41.0", "True", "0"]  # compiled and saved
    files = sorted(p for p in cache.rglob("*") if p.suffix in (".nbi", ".nbc"))
    assert {p.suffix for p in files} == {".nbi", ".nbc"}
    second = _run(tmp_path, "ours", cache)
    assert second.stdout.split() == ["41.0", "True", "1"]  # loaded from the cache
    for p in files:
        p.write_bytes(b"not a pickle\n")
    # numba's own cache fails on the same files (the case being guarded) ...
    plain = _run(tmp_path, "plain", cache)
    assert plain.returncode != 0
    for p in files:
        p.write_bytes(b"not a pickle\n")
    damaged = _run(tmp_path, "ours", cache)
    assert damaged.returncode == 0, damaged.stderr
    assert damaged.stdout.split() == ["41.0", "True", "0"]  # recompiled
    again = _run(tmp_path, "ours", cache)
    assert again.stdout.split() == ["41.0", "True", "1"]  # and cached again


@pytest.mark.parametrize(
    "module, names",
    [
        ("quadavoid.sim.kernels", ("run_batch", "run_batch_parallel")),
        ("quadavoid.avoidance._kernel", ("evaluate_scalar", "evaluate_batch_parallel")),
        ("quadavoid.avoidance._dbscan", ("dbscan_labels",)),
        ("quadavoid.recon._match_kernel", ("nearest_two_and_reverse",)),
    ],
)
def test_project_kernels_use_the_cache(module, names):
    import importlib

    from quadavoid.jit import cached

    mod = importlib.import_module(module)
    for name in names:
        assert cached(getattr(mod, name)), f"{module}.{name}"
