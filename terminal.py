"""The command line's plumbing: the error boundary, quiet libraries, progress, the parsers.

No command lives here (they are in :mod:`quadavoid.cli`); this is how every command keeps the
promise that bad input is one plain line on stderr with exit code 2, that libraries' own
chatter stays off stderr unless asked for, and that long work shows progress (a bar on a
terminal, plain periodic lines otherwise). One parser per notation ("I:J", "x,y,z", "k=v").
"""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import logging
import os
import signal
import sys
import time
import types
import warnings
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import typer
from rich.console import Console

from quadavoid.errors import InputError, OptionsError, OutputExistsError, QuadavoidError


def one_line(text: Any) -> str:
    return " ".join(str(text).split())


def _is_cv2_error(exc: BaseException) -> bool:
    return type(exc).__module__.startswith("cv2") and type(exc).__name__ == "error"


def describe_error(exc: BaseException, field_name: Callable[[str], str] = str) -> str | None:
    """The one-line message of an expected failure, or None for a bug. ``field_name`` names an
    options field as the user knows it (the CLI gives its flag)."""
    import tomllib

    if isinstance(exc, OptionsError):
        return f"{field_name(exc.field)} {one_line(exc.detail)}"
    if isinstance(exc, QuadavoidError):
        return one_line(exc)
    if isinstance(exc, OSError):
        where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
        what = exc.strerror or one_line(exc)
        return f"{what}: {where}" if where else what
    if _is_cv2_error(exc):
        detail = getattr(exc, "err", None) or one_line(exc)
        return f"OpenCV cannot use the input: {one_line(detail)}"
    if isinstance(exc, tomllib.TOMLDecodeError):
        return f"invalid TOML: {one_line(exc)}"
    if isinstance(exc, json.JSONDecodeError):
        return f"invalid JSON: {one_line(exc)}"
    if isinstance(exc, UnicodeDecodeError):
        return f"not a text file ({exc.encoding} cannot decode it)"
    return None


@contextlib.contextmanager
def quiet_libraries(verbose: bool) -> Iterator[None]:
    """Keep Python-level chatter (warnings, pooch's and numba's loggers) off stderr unless
    --verbose. Native libraries are silenced at the file-descriptor level by :func:`main`."""
    if verbose:
        yield
        return
    names = ("pooch", "numba", "matplotlib", "PIL", "distributed")
    loggers = [logging.getLogger(name) for name in names]
    levels = [lg.level for lg in loggers]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for lg in loggers:
            lg.setLevel(logging.ERROR)
        try:
            yield
        finally:
            for lg, level in zip(loggers, levels, strict=True):
                lg.setLevel(level)


class ProgressView:
    """The ``progress(stage, done, total)`` callback the actions take, drawn on stderr."""

    PLAIN_PERIOD_S = 15.0

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.rich = None
        self.tasks: dict[str, Any] = {}
        self.started = time.monotonic()
        self.last_line = -float("inf")

    def __enter__(self) -> ProgressView:
        if self.enabled and sys.stderr.isatty():
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.rich = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("eta"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self.rich.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.rich is not None:
            self.rich.__exit__(*exc)

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self.rich is not None:
            if stage not in self.tasks:
                self.tasks[stage] = self.rich.add_task(stage, total=total)
            self.rich.update(self.tasks[stage], completed=done, total=total)
            return
        now = time.monotonic()
        elapsed = now - self.started
        # Silent for short work (a quick failure stays one line), then a line every period.
        if elapsed < self.PLAIN_PERIOD_S or now - self.last_line < self.PLAIN_PERIOD_S:
            return
        self.last_line = now
        eta = "" if done == 0 else f", eta {elapsed * (total - done) / done:.0f} s"
        sys.stderr.write(f"{stage}: {done}/{total} ({elapsed:.0f} s{eta})\n")
        sys.stderr.flush()

    def step_callback(self, stage: str, total: int) -> Callable[..., None]:
        """A callback counting calls (``on_frame=view.step_callback("frames", n)``)."""
        count = [0]

        def step(*_: Any) -> None:
            count[0] += 1
            self(stage, count[0], total)

        return step


def silence_native_stderr() -> None:
    """Point file descriptor 2 at /dev/null for the native libraries (libpng, libjpeg, OpenCV,
    glog in pycolmap), while Python's ``sys.stderr`` keeps writing to the real stderr."""
    try:
        saved = os.dup(2)
    except OSError:
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    os.close(devnull)
    encoding = getattr(sys.stderr, "encoding", None) or "utf-8"
    sys.stderr = open(saved, "w", buffering=1, encoding=encoding, errors="backslashreplace")


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that staged outputs are cleaned up on the way."""


def on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated()


def exit_at_once_on_signal() -> None:
    """From now on SIGINT and SIGTERM end the process at once (exit 130 / 143, no further
    cleanup). Installed once a command has ended: the interpreter's own shutdown (joining
    worker processes, for one) must not turn a second Ctrl-C or SIGTERM into a traceback."""

    def now(signum: int, frame: Any) -> None:
        os._exit(130 if signum == signal.SIGINT else 143)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, now)


def skip_final_collection() -> None:
    """Move every live object to the collector's permanent generation (``gc.freeze``) once a
    command has ended: the interpreter's shutdown then does not traverse them all once more
    (the numba, scipy and OpenCV modules a flight loads make that a third of a second)."""
    gc.freeze()


def failure(exc: BaseException, field_name: Callable[[str], str], debug: bool) -> tuple[str, int]:
    """The error line and exit code of an exception that ended a command: 2 for bad input,
    130/143 for SIGINT/SIGTERM, 1 (with the traceback on stderr when ``debug``) for a bug."""
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted; nothing was published", 130
    if isinstance(exc, Terminated):
        return "terminated; nothing was published", 143
    line = describe_error(exc, field_name)
    if line is not None:
        if isinstance(exc, OutputExistsError):
            line += "; pass --force to overwrite it"
        return line, 2
    if debug:
        import traceback

        traceback.print_exception(exc, file=sys.stderr)
    name = type(exc).__name__
    return f"internal error, a bug in quadavoid ({name}: {one_line(exc)}); run with --debug", 1


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


# Parsers of the command line's notations, one per notation. Errors name the flag.


def parse_pair(text: str, flag: str) -> tuple[int, int]:
    """``"I:J"`` → (I, J): two frame indices, 0 ≤ I < J."""
    left, sep, right = text.partition(":")
    try:
        i, j = int(left), int(right)
    except ValueError:
        raise InputError(f"{flag} expects I:J (two frame indices), got {text!r}") from None
    if not sep or i < 0 or j <= i:
        raise InputError(f"{flag} expects I:J with 0 <= I < J, got {text!r}")
    return i, j


def parse_floats(text: str | None, flag: str, n: int = 3) -> tuple[float, ...] | None:
    """``"x,y,z"`` → n finite floats; None stays None."""
    if text is None:
        return None
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n or not all(abs(v) < float("inf") for v in values):
        raise InputError(f"{flag} expects {n} finite numbers separated by commas, got {text!r}")
    return values


def parse_goal(text: str | None, flag: str) -> tuple[int | None, tuple[float, ...] | None]:
    """``"frame:J"`` → (J, None); ``"x,y,z"`` → (None, (x, y, z)); None → (None, None)."""
    if text is None or not text.startswith("frame:"):
        return None, parse_floats(text, flag)
    try:
        j = int(text[len("frame:") :])
    except ValueError:
        j = -1
    if j < 0:
        raise InputError(f"{flag} expects frame:J (a frame index) or x,y,z, got {text!r}")
    return j, None


def parse_assignments(
    text: str, flag: str, keys: tuple[str, ...], form: str | None = None
) -> dict[str, float]:
    """``"d=3,theta=20"`` → {"d": 3.0, "theta": 20.0}: every key once, nothing else; ``form``
    says what is expected (``d=METRES,theta=DEGREES``)."""
    form = form or ",".join(k + "=NUMBER" for k in keys)
    values: dict[str, float] = {}
    for part in text.split(","):
        key, sep, raw = (s.strip() for s in part.partition("="))
        if not sep or key not in keys or key in values:
            raise InputError(f"{flag} expects {form}, each once, got {text!r}")
        try:
            values[key] = float(raw)
        except ValueError:
            raise InputError(f"{flag}: {key}={raw!r} is not a number") from None
    if set(values) != set(keys):
        raise InputError(f"{flag} needs both {' and '.join(keys)}, got {text!r}")
    return values


def parse_names(text: str) -> tuple[str, ...]:
    """``"a, b"`` → ("a", "b")."""
    return tuple(n.strip() for n in text.split(",") if n.strip())


def parse_board(text: str, flag: str) -> tuple[int, int]:
    """``"9x6"`` → (9, 6)."""
    cols, x, rows = text.lower().partition("x")
    if not (x and cols.isdigit() and rows.isdigit()):
        raise InputError(f"{flag} expects COLSxROWS (inner corners, e.g. 9x6), got {text!r}")
    return int(cols), int(rows)


def show_table(console: Console, title: str, columns: list[str], rows: list[list[Any]]) -> None:
    """A rich table whose cells are plain text (never markup); the first two columns left."""
    from rich.table import Table
    from rich.text import Text

    table = Table(title=title)
    for c in columns:
        table.add_column(c, justify="left" if c in columns[:2] else "right")
    for row in rows:
        table.add_row(*(v if isinstance(v, Text) else Text(str(v)) for v in row))
    console.print(table)


def fmt(value: Any, spec: str) -> str:
    return "" if value is None else format(value, spec)


# The command line's global flags (``quadavoid -v -q --debug …``), set by its root callback.
settings = types.SimpleNamespace(verbose=False, quiet=False, debug=False)
F = TypeVar("F", bound=Callable[..., Any])


def cli_errors(flags: dict[str, str] | None = None) -> Callable[[F], F]:
    """The error boundary of one command (see the module doc); ``flags`` maps options fields to
    the command's flags where the names differ (``{"noise_sigma": "--noise"}``)."""
    flag_map = flags or {}

    def field_flag(field: str) -> str:
        return flag_map.get(field, "--" + field.replace("_", "-"))

    def decorate(fn: F) -> F:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            with contextlib.suppress(ValueError):  # not the main thread: leave SIGTERM alone
                signal.signal(signal.SIGTERM, on_sigterm)
            try:
                with quiet_libraries(settings.verbose):
                    return fn(*args, **kwargs)
            except typer.Exit:
                raise
            except (Exception, KeyboardInterrupt, Terminated) as exc:
                line, code = failure(exc, field_flag, settings.debug)
                raise fail(line, json_out=bool(kwargs.get("json_out")), code=code) from None

        return wrapper  # type: ignore[return-value]

    return decorate


def fail(message: str, *, json_out: bool = False, code: int = 2) -> typer.Exit:
    """Write one error line (and ``{"error": ...}`` under --json); return the Exit to raise."""
    if json_out:
        print_json({"error": message})
    sys.stderr.write(f"error: {message}\n")
    sys.stderr.flush()
    return typer.Exit(code=code)
