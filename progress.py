"""Progress reporting of long actions: ``progress(stage, done, total)``, drawn by the caller.

An action takes ``progress: ProgressFn | None`` and reports each finished unit of work; the
library never draws anything itself (the CLI turns the calls into a progress bar).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

ProgressFn = Callable[[str, int, int], None]


class Stage:
    """Counts the units of one stage of work and reports each to ``progress``.

    ``Stage(progress, "reading images", 12)`` is a callable taking (and ignoring) one argument,
    so that it can be passed where the library expects an ``on_view``/``on_pair`` callback.
    """

    def __init__(self, progress: ProgressFn | None, text: str, total: int) -> None:
        self.progress = progress
        self.text = text
        self.total = int(total)
        self.done = 0

    def __call__(self, _item: Any = None) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(self.text, self.done, self.total)


class Laps:
    """Time per named stage: each ``lap("stage")`` adds the wall time since the previous lap
    (or since construction) to ``times["stage"]`` and the process's CPU time (all its threads)
    to ``cpu["stage"]``. On a shared machine the CPU time is the steadier figure: waiting for a
    core counts in the wall time only."""

    def __init__(self) -> None:
        self.times: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self._tic = time.perf_counter()
        self._cpu_tic = time.process_time()

    def __call__(self, name: str) -> None:
        now, cpu = time.perf_counter(), time.process_time()
        self.times[name] = self.times.get(name, 0.0) + now - self._tic
        self.cpu[name] = self.cpu.get(name, 0.0) + cpu - self._cpu_tic
        self._tic, self._cpu_tic = now, cpu
