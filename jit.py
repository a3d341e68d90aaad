"""numba's ``njit`` with an on-disk cache that can never stop a run.

Every kernel of the project is compiled once per install and loaded from numba's cache after
that (compiling them all costs ~20 s, loading them well under one). numba itself fails in two
ways a user cannot act on:

* no writable cache location (a read-only install and a read-only home): ``cache=True`` raises
  ``RuntimeError`` when the function is decorated, i.e. when the module is imported;
* a damaged cache file (a foreign or truncated index or data file): the first call raises
  whatever unpickling the bytes raises (``ValueError``, ``EOFError``, …).

:func:`njit` keeps the cache where it can and otherwise compiles in the process: without a
writable location the kernels are compiled on first call (slower, never wrong); a damaged index
is emptied and the kernel compiled and cached again.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
from numba.core.caching import FunctionCache


class _RepairingCache(FunctionCache):
    """numba's per-function cache, reading a damaged file as a miss (and emptying the index
    so that the fresh compilation is saved over it) and never failing a save."""

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        try:
            return super().load_overload(sig, target_context)
        except Exception:
            try:
                self.flush()
            except Exception:
                pass
            return None

    def save_overload(self, sig: Any, data: Any) -> None:
        try:
            super().save_overload(sig, data)
        except Exception:
            pass


def cached(dispatcher: Any) -> bool:
    """Whether a kernel made by :func:`njit` reads and writes numba's on-disk cache."""
    return isinstance(getattr(dispatcher, "_cache", None), _RepairingCache)


def njit(**options: Any) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit(**options)`` with the on-disk cache of this module (``cache`` is implied)."""
    if "cache" in options:
        raise TypeError("njit caches always; do not pass cache")

    def decorate(func: Callable[..., Any]) -> Any:
        dispatcher = numba.njit(cache=False, **options)(func)
        try:
            dispatcher._cache = _RepairingCache(dispatcher.py_func)
        except RuntimeError:  # no writable cache location: compile in every process
            pass
        return dispatcher

    return decorate
