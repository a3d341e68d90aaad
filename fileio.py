"""All-or-nothing outputs: files and folders are built beside their target, then published.

* A single file is written to a temporary sibling and renamed onto the target.
* A folder is built in a temporary sibling (:func:`staged_dir`) and published with one rename
  at the end; until then the target does not exist, so a crash, an error or a signal half-way
  leaves nothing behind (the staging folder is removed on the way out).
* Publication never replaces something that appeared meanwhile: without ``force`` it uses
  ``renameat2(RENAME_NOREPLACE)`` (or an exclusive ``mkdir`` where the system lacks it), so of two
  runs writing the same target exactly one wins and the other gets :class:`OutputExistsError`.
  With ``force`` the old output is moved aside first, and only deleted once the new one is in
  place (restored if publication fails).

Errors name the path, never a command-line flag: the caller knows which flag gave the path.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from quadavoid.errors import InputError, OutputExistsError

_AT_FDCWD = -100
_RENAME_NOREPLACE = 1


def check_writable(path: str | os.PathLike[str], *, force: bool) -> Path:
    """Return ``path`` as a Path; raise if it exists and ``force`` is False, or if it cannot be
    an output at all (its nearest existing ancestor is not a folder)."""
    p = Path(path)
    if os.path.lexists(p) and not force:
        raise OutputExistsError(f"{p} already exists")
    ancestor = p.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if ancestor.exists() and not ancestor.is_dir():
        raise InputError(f"cannot write {p}: {ancestor} is not a folder")
    try:  # can anything be created there? (root passes every permission check, /proc does not)
        os.rmdir(tempfile.mkdtemp(prefix=".quadavoid-probe-", dir=ancestor))
    except OSError as exc:
        raise InputError(f"cannot write {p}: {ancestor} is not writable ({exc.strerror})") from None
    return p


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _rename_noreplace(src: Path, dst: Path) -> None:
    """Rename ``src`` to ``dst``, failing with OutputExistsError if ``dst`` exists."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        renameat2 = None
    if renameat2 is not None:
        if (
            renameat2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), _RENAME_NOREPLACE)
            == 0
        ):
            return
        err = ctypes.get_errno()
        if err == errno.EEXIST:
            raise OutputExistsError(f"{dst} already exists (it appeared while this run worked)")
        if err not in (errno.ENOSYS, errno.EINVAL):
            raise OSError(err, os.strerror(err), str(dst))
    # No renameat2 here: claim the name with an exclusive mkdir/open, then rename over the
    # claim (an empty folder or file of our own).
    try:
        if src.is_dir():
            os.mkdir(dst)
        else:
            os.close(os.open(dst, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        raise OutputExistsError(
            f"{dst} already exists (it appeared while this run worked)"
        ) from None
    os.replace(src, dst)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def is_empty_dir(path: Path) -> bool:
    """An existing folder with nothing in it (an output made ready for a run counts as free)."""
    return path.is_dir() and not path.is_symlink() and not any(path.iterdir())


def publish(staging: Path, target: Path, *, force: bool, replace_empty: bool = False) -> Path:
    """Move a finished ``staging`` file or folder onto ``target`` in one rename (see module doc).

    ``replace_empty``: ``target`` was an empty folder made for the output; a rename replaces it
    while it is still empty, and fails if anything appeared in it meanwhile."""
    target = Path(target)
    if replace_empty and staging.is_dir() and is_empty_dir(target):
        try:
            os.rename(staging, target)  # replaces an empty folder, atomically
            return target
        except OSError as exc:
            if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise
            raise OutputExistsError(f"{target} is no longer empty (written meanwhile)") from None
    if not os.path.lexists(target):
        _rename_noreplace(staging, target)
        return target
    if not force:
        raise OutputExistsError(f"{target} already exists (it appeared while this run worked)")
    if not staging.is_dir() and not target.is_dir():
        os.replace(staging, target)  # a file over a file: one atomic step
        return target
    aside = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
    os.rmdir(aside)
    os.rename(target, aside)
    try:
        _rename_noreplace(staging, target)
    except BaseException:
        os.rename(aside, target)  # put the old output back: nothing lost
        raise
    _remove(aside)
    return target


@contextlib.contextmanager
def _created_parents(path: Path) -> Iterator[None]:
    """Create ``path``'s missing parent folders; remove the ones created if the body fails."""
    missing = []
    parent = path.parent
    while not parent.exists():
        missing.append(parent)
        parent = parent.parent
    for folder in reversed(missing):
        folder.mkdir()
    try:
        yield
    except BaseException:
        for folder in missing:  # innermost first; only if still empty
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


@contextlib.contextmanager
def staged_dir(path: str | os.PathLike[str], *, force: bool) -> Iterator[Path]:
    """Yield an empty staging folder beside ``path``; publish it onto ``path`` on success.

    The existence check runs on entry (before any work) and again at publication. On any
    exception, KeyboardInterrupt or SystemExit the staging folder is removed and ``path`` is
    left as it was. An existing empty folder counts as free (``mkdir out; … --out out``).
    """
    target = Path(path)
    empty = is_empty_dir(target)
    if not empty:
        check_writable(target, force=force)
    if os.path.lexists(target) and Path.cwd().resolve().is_relative_to(target.resolve()):
        raise InputError(f"{target} holds the current folder; it cannot be replaced")
    with _created_parents(target):
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.staging-", dir=target.parent))
        try:
            os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes it private (0700)
            yield staging
            publish(staging, target, force=force, replace_empty=empty)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, force: bool) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    The temporary file keeps the target's suffix so that writers which pick a format from the
    extension (``cv2.FileStorage``, ``cv2.imwrite``, matplotlib) behave as for the target.
    On any exception the temporary file is removed and the target is left untouched.
    """
    target = check_writable(path, force=force)
    if target.is_dir():
        raise InputError(f"{target} is a folder; this output is a file")
    with _created_parents(target):
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=target.parent
        )
        os.close(fd)
        tmp = Path(tmp_name)
        try:
            yield tmp
            # mkstemp creates the file private (0600); give it the permissions open() would.
            os.chmod(tmp, 0o666 & ~_umask())
            publish(tmp, target, force=force)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


def write_text_atomic(path: str | os.PathLike[str], text: str, *, force: bool) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_path(path, force=force) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_with_atomic(
    path: str | os.PathLike[str], writer: Callable[[Path], None], *, force: bool
) -> Path:
    """Call ``writer(tmp_path)`` and move its result onto ``path`` atomically."""
    with atomic_path(path, force=force) as tmp:
        writer(tmp)
    return Path(path)
