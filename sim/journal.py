"""A campaign's staging folder: its parameters, and its flights streamed to CSV as they finish.

A campaign writing to ``OUT`` works in the sibling ``.OUT.partial/`` (:func:`staging_dir`) and
publishes it as ``OUT`` with one rename at the end (:func:`publish`). While it runs, the folder
holds

- ``campaign.json``: the parameters every flight depends on (:class:`CampaignParams`);
- ``flights.csv``: the header, then one row per finished flight, appended and flushed as each
  one arrives, in the order they finish.

An interrupted campaign leaves that folder behind; resuming it (:meth:`FlightJournal.open`
with ``resume=True``) checks that the parameters are the same, reads the rows (a last line cut
short by a kill is dropped), and the campaign flies only the (scene, controller) pairs missing.
Rows are keyed by (scene, controller): a pair is never counted twice. At the end the campaign
rewrites ``flights.csv`` sorted by scene and controller, so the published file is the same
whatever order the flights finished in, whichever executor ran them, and however many times
the campaign was interrupted.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import hashlib
import io
import json
import os
import shutil
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from quadavoid import fileio
from quadavoid.errors import OptionsError, OutputExistsError, QuadavoidError

PARAMS_FILE = "campaign.json"
FLIGHTS_FILE = "flights.csv"
_FORMAT = 1
_LOCK = ".lock"


class ResumeError(QuadavoidError):
    """There is no interrupted campaign to resume where one was asked for, or it is broken."""


@dataclass(frozen=True)
class CampaignParams:
    """Everything a campaign's flights depend on; a resumed campaign must match them all.

    The executor and the worker count are not among them: they do not change any flight.
    """

    scenes: int
    seed: int
    vision: str
    controllers: tuple[str, ...]
    distribution: str  # the name or path given (informative)
    distribution_sha256: str  # of the distribution file's bytes: what is compared
    drop_uncertain: bool = True  # render vision: uncertain poses give no points

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CampaignParams:
        names = {f.name for f in fields(cls)}
        # drop_uncertain is newer than the format: a campaign.json without it dropped them
        missing = names - set(d) - {"drop_uncertain"}
        if missing:
            raise ResumeError(f"{PARAMS_FILE} lacks {', '.join(sorted(missing))}")
        kinds = {"scenes": int, "seed": int, "drop_uncertain": bool, "controllers": list}
        for k in names & set(d):
            kind = kinds.get(k, str)
            ok = isinstance(d[k], kind) and (kind is bool or not isinstance(d[k], bool))
            if kind is list:
                ok = ok and all(isinstance(c, str) for c in d[k])
            if not ok:
                raise ResumeError(f"{PARAMS_FILE}: {k} is {d[k]!r}, not a {kind.__name__}")
        return cls(**{k: (tuple(d[k]) if k == "controllers" else d[k]) for k in names if k in d})

    def to_dict(self) -> dict[str, Any]:
        return dict(asdict(self), controllers=list(self.controllers))


def file_sha256(path: str | os.PathLike[str]) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def staging_dir(out: str | os.PathLike[str]) -> Path:
    """The folder a campaign publishing to ``out`` works in: ``.NAME.partial`` beside it."""
    p = Path(out)
    return p.parent / f".{p.name}.partial"


class FlightJournal:
    """``flights.csv`` in a staging folder, open for appending; rows keyed by ``key(row)``."""

    def __init__(
        self,
        folder: Path,
        params: CampaignParams,
        fields_: tuple[str, ...],
        key: Callable[[dict[str, Any]], tuple[Any, ...]],
        parse: Callable[[dict[str, str]], dict[str, Any]],
        *,
        resume: bool,
    ):
        self.folder, self.params, self.fields, self.key = folder, params, fields_, key
        self.rows: dict[tuple[Any, ...], dict[str, Any]] = {}
        self.resumed = 0
        path = folder / FLIGHTS_FILE
        if resume:
            self.rows = _read_rows(path, fields_, key, parse)
            self.resumed = len(self.rows)
        else:
            _write_header(path, fields_)
        self._file = path.open("a", encoding="utf-8", newline="")
        self._csv = csv.DictWriter(self._file, fieldnames=fields_, lineterminator="\n")

    @classmethod
    @contextlib.contextmanager
    def open(
        cls,
        folder: str | os.PathLike[str],
        params: CampaignParams,
        fields_: tuple[str, ...],
        key: Callable[[dict[str, Any]], tuple[Any, ...]],
        parse: Callable[[dict[str, str]], dict[str, Any]],
        *,
        resume: bool = False,
        force: bool = False,
    ) -> Iterator[FlightJournal]:
        """Start a journal in ``folder`` (a new campaign) or continue the one there (``resume``).

        A new campaign refuses a folder holding another interrupted campaign unless ``force``
        (then it is cleared). Resuming refuses a folder made with other parameters, naming the
        first field that differs. The folder is locked while open: a second campaign on the
        same folder is refused, not mixed in.
        """
        folder = Path(folder)
        if resume and not resumable(folder):
            raise ResumeError(f"no interrupted campaign to resume in {folder}")
        fresh = not resume and _create(folder, params)
        with _locked(folder):
            if resume:
                _check_params(folder, params)
            elif not fresh:
                leftovers = [p for p in folder.iterdir() if p.name != _LOCK]
                if leftovers and not force:
                    raise OutputExistsError(
                        f"{folder} holds an interrupted campaign; resume it, "
                        "or start over with force"
                    )
                for p in leftovers:
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
                _write_params(folder, params)
            journal = cls(folder, params, fields_, key, parse, resume=resume)
            try:
                yield journal
            finally:
                journal._file.close()

    def __contains__(self, key: tuple[Any, ...]) -> bool:
        return key in self.rows

    def append(self, row: dict[str, Any]) -> bool:
        """Record one finished flight (flushed at once); False if its key is already there."""
        k = self.key(row)
        if k in self.rows:
            return False
        self._csv.writerow({f: row.get(f) for f in self.fields})
        self._file.flush()
        self.rows[k] = row
        return True

    def rewrite_sorted(self, order: Callable[[dict[str, Any]], Any]) -> Path:
        """Replace ``flights.csv`` by its rows sorted by ``order`` (atomically: a kill here leaves
        either file, and both are complete journals)."""
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=self.fields, lineterminator="\n")
        writer.writeheader()
        for row in sorted(self.rows.values(), key=order):
            writer.writerow({f: row.get(f) for f in self.fields})
        self._file.close()
        path = self.folder / FLIGHTS_FILE
        tmp = path.with_name(f".{FLIGHTS_FILE}.tmp")
        tmp.write_text(buf.getvalue(), encoding="utf-8")
        os.replace(tmp, path)
        self._file = path.open("a", encoding="utf-8", newline="")
        self._csv = csv.DictWriter(self._file, fieldnames=self.fields, lineterminator="\n")
        return path


def publish(staging: str | os.PathLike[str], out: str | os.PathLike[str], *, force: bool) -> Path:
    """Drop the journal's lock and publish the finished ``staging`` folder as ``out``
    (:func:`quadavoid.fileio.publish`: one rename, never over something that appeared)."""
    staging = Path(staging)
    (staging / _LOCK).unlink(missing_ok=True)
    return fileio.publish(staging, Path(out), force=force, replace_empty=True)


def resumable(folder: str | os.PathLike[str]) -> bool:
    """Whether the staging ``folder`` holds an interrupted campaign (its whole parameters)."""
    return (Path(folder) / PARAMS_FILE).is_file()


def _create(folder: Path, params: CampaignParams) -> bool:
    """Make ``folder`` appear at once, holding its ``campaign.json``: an interruption at any
    point leaves no folder or one that can be resumed, never one half-made. False if the
    folder is already there (the caller's leftover check decides)."""
    if folder.exists():
        return False
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.with_name(f"{folder.name}.{os.getpid()}.new")
    try:
        tmp.mkdir()
        _write_params(tmp, params)
        try:
            os.rename(tmp, folder)
        except OSError:
            if folder.is_dir():
                return False  # another campaign made it first: the lock decides
            raise
        return True
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _write_params(folder: Path, params: CampaignParams) -> None:
    """``campaign.json``, written whole or not at all."""
    text = json.dumps({"format": _FORMAT, **params.to_dict()}, indent=2) + "\n"
    fileio.write_text_atomic(folder / PARAMS_FILE, text, force=True)


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    fd = os.open(folder / _LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise OutputExistsError(f"another campaign is running in {folder}") from exc
        yield
    finally:
        os.close(fd)


def read_params(folder: str | os.PathLike[str]) -> CampaignParams:
    """The parameters of the interrupted campaign in the staging ``folder``."""
    path = Path(folder) / PARAMS_FILE
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ResumeError(f"cannot read {path}: {exc}") from exc
    if not isinstance(stored, dict):
        kind = {list: "array", str: "string", bool: "boolean", int: "number", float: "number"}
        shown = kind.get(type(stored), "null")
        raise ResumeError(f"{path} holds a JSON {shown}, not a campaign's parameters (an object)")
    if stored.get("format") != _FORMAT:
        raise ResumeError(f"{path} has format {stored.get('format')!r}, not {_FORMAT}")
    return CampaignParams.from_dict(stored)


def _check_params(folder: Path, params: CampaignParams) -> None:
    old = read_params(folder)
    for f in fields(CampaignParams):
        if f.name == "distribution":
            continue  # the same file may be named differently; its content is compared
        a, b = getattr(params, f.name), getattr(old, f.name)
        if a != b:
            field = "distribution" if f.name == "distribution_sha256" else f.name
            shown = (params.distribution, old.distribution) if field == "distribution" else (a, b)
            raise OptionsError(
                field,
                f"is {shown[0]!r}, but the campaign in {folder} was made with {shown[1]!r}"
                + (" (different content)" if field == "distribution" else "")
                + "; resume it with the same value, or start a new campaign",
            )


def _write_header(path: Path, fields_: tuple[str, ...]) -> None:
    with path.open("w", encoding="utf-8", newline="") as f:
        csv.DictWriter(f, fieldnames=fields_, lineterminator="\n").writeheader()


def _read_rows(
    path: Path,
    fields_: tuple[str, ...],
    key: Callable[[dict[str, Any]], tuple[Any, ...]],
    parse: Callable[[dict[str, str]], dict[str, Any]],
) -> dict[tuple[Any, ...], dict[str, Any]]:
    if not path.is_file():
        _write_header(path, fields_)
        return {}
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        # The last row was cut short (a kill in the middle of a write): drop it, fly it again.
        text = text[: text.rfind("\n") + 1]
        with path.open("r+", encoding="utf-8") as f:
            f.truncate(len(text.encode("utf-8")))
    if not text:
        _write_header(path, fields_)
        return {}
    reader = csv.DictReader(io.StringIO(text))
    if tuple(reader.fieldnames or ()) != fields_:
        raise ResumeError(f"{path} has columns {reader.fieldnames}, expected {list(fields_)}")
    rows: dict[tuple[Any, ...], dict[str, Any]] = {}
    for n, raw in enumerate(reader, start=2):
        try:
            row = parse(raw)
        except (TypeError, ValueError) as exc:
            raise ResumeError(f"{path} line {n} is not a flight row: {exc}") from exc
        rows.setdefault(key(row), row)
    return rows
