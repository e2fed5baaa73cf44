"""Output folders that are written whole or not at all.

:func:`staged_folder` gives a temporary folder beside the target (same parent, so the
final rename stays on one file system), named ``.NAME.hydronet-tmp-XXXXXXXX``. Everything
is written there; only when the body finished does the temporary folder take the target's
name. A target that already exists is replaced only then (it is renamed aside, the new
folder renamed in, and the old one deleted), so an exception, Ctrl-C or SIGTERM (when the
caller turns it into an exception, as the ``hydronet`` command does) leaves the previous
folder or nothing, never a half-written one, and no temporary folder.

:func:`staged_files` does the same for files joining a folder that is written
incrementally (a resumable study): each file appears whole or not at all.

Every file-system fault becomes one :class:`~hydronet.errors.OutputError` naming the path
and the cause (:func:`writing`); :func:`check_output_folder` finds the usual ones (a parent
that is a file, a name too long, a folder that cannot be written) before any work is done.
"""

from __future__ import annotations

import errno
import os
import secrets
import shutil
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from hydronet.errors import InputError, OutputError

TMP_TAG = "hydronet-tmp"
OLD_TAG = "hydronet-old"
DEFAULT_NAME_MAX = 255  # bytes in a file name (Linux, macOS, Windows' NTFS in characters)
PREFIX_NAME_BYTES = 100  # of the target's name kept in a temporary name (NAME_MAX is 255)
RESULT_MARKERS = ("settings.json",)  # a folder holding one of these may be replaced
LEGACY_MARKERS = ("spectrum.csv", "resonances.csv")  # spectrum folders of earlier versions

_HINTS = {errno.ENOSPC: " (the disk is full)", errno.EDQUOT: " (the disk quota is used up)",
          errno.EROFS: "", errno.EACCES: "", errno.EPERM: "",
          errno.ENAMETOOLONG: " (a file or folder name is longer than the file system allows)"}


def output_error(path: str | Path, exc: OSError, staging: Path | None = None) -> OutputError:
    """One-line error for the file-system fault ``exc`` met while writing ``path``; a file
    inside the temporary folder ``staging`` is named by its final place in ``path``."""
    where = Path(path)
    if exc.filename and staging is not None:
        with suppress(TypeError, ValueError):  # a file outside the staging folder
            where = where / Path(os.fsdecode(exc.filename)).relative_to(staging)
    cause = exc.strerror or str(exc) or type(exc).__name__
    return OutputError(f"cannot write {where}: {cause}{_HINTS.get(exc.errno, '')}")


@contextmanager
def writing(path: str | Path, staging: Path | None = None) -> Iterator[None]:
    """Turn an ``OSError`` raised inside the block into :func:`output_error` for ``path``."""
    try:
        yield
    except OSError as exc:
        raise output_error(path, exc, staging) from exc


def check_output_folder(target: str | Path, resume: bool = False) -> Path:
    """``target`` as a Path if a folder can be written there, else an error saying why.

    Changes nothing on disk. Refused: an empty name, an existing file, a parent path that
    is a file, a name longer than the file system allows, a folder to create in (or, with
    ``resume``, the existing folder to add to) that cannot be written (read-only file
    system or no permission). Unless ``resume`` (a folder written incrementally, such as a
    study's): the working folder or one of its parents, and an existing folder that is not
    empty and holds no ``settings.json`` (it is not a hydronet result, and replacing it
    would delete it).
    """
    if isinstance(target, str) and not target.strip():
        raise InputError("the output folder's name is empty: give a folder, e.g. --out results")
    path = Path(target)
    absolute = Path(os.path.abspath(path))
    for name in absolute.parts:  # before any look-up, which would fail on such a name
        _check_name(path, name, DEFAULT_NAME_MAX)
    with writing(path):
        return _check_folder(path, absolute, resume)


def _check_folder(path: Path, absolute: Path, resume: bool) -> Path:
    cwd = Path.cwd()
    if not resume and (absolute == cwd or absolute in cwd.parents):
        raise OutputError(f"cannot write {path}: it is the working folder or one of its "
                          f"parents; give a new folder")
    if path.is_symlink() or path.exists():
        if not path.is_dir():
            raise OutputError(f"cannot write {path}: it exists and is not a folder")
        if resume:
            _check_writable(path, path)
            return path
        if not _replaceable(path):
            raise OutputError(f"cannot write {path}: the folder exists and is not a hydronet "
                              f"result (it holds files but no settings.json), so it is not "
                              f"replaced; give a new folder or remove it")
    missing = [absolute.name]
    ancestor = absolute.parent
    while not (ancestor.exists() or ancestor.is_symlink()):
        missing.append(ancestor.name)
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"cannot write {path}: {ancestor} is a file, not a folder")
    name_max = _pathconf(ancestor, "PC_NAME_MAX", DEFAULT_NAME_MAX)
    for name in missing:
        _check_name(path, name, name_max)
    path_max = _pathconf(ancestor, "PC_PATH_MAX", 4096)
    if len(os.fsencode(str(absolute))) + 1 > path_max:
        raise OutputError(f"cannot write {path}: the path is longer than the {path_max} bytes "
                          f"the file system allows")
    _check_writable(path, ancestor)
    return path


def _check_name(path: Path, name: str, name_max: int) -> None:
    size = len(os.fsencode(name))
    if size > name_max:
        shown = name if len(name) <= 40 else name[:40] + "…"
        raise OutputError(f"cannot write {path}: the name {shown!r} is {size} bytes long, "
                          f"longer than the {name_max} the file system allows")


def _check_writable(path: Path, folder: Path) -> None:
    if not os.access(folder, os.W_OK | os.X_OK):
        cause = "read-only file system" if _read_only(folder) else "permission denied"
        raise OutputError(f"cannot write {path}: {cause} in {folder}")


@contextmanager
def staged_folder(target: str | Path) -> Iterator[Path]:
    """Yield an empty temporary folder beside ``target``; when the block ends without an
    exception it becomes ``target`` (replacing an earlier result there). Otherwise it is
    deleted and ``target`` is left as it was. File-system faults raise
    :class:`~hydronet.errors.OutputError` naming ``target`` and the cause."""
    target = check_output_folder(target)
    # a link to a folder stays a link: the folder it points to is replaced
    place = Path(os.path.realpath(target)) if target.is_symlink() else target
    tmp: Path | None = None
    try:
        with writing(target):
            place.parent.mkdir(parents=True, exist_ok=True)
            tmp = _new_folder(place.parent, _hidden_prefix(place, TMP_TAG))
        with writing(target, tmp):
            yield tmp
        with writing(target):
            _commit(tmp, place)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def staged_files(folder: str | Path) -> Iterator[Path]:
    """Yield an empty temporary folder inside the existing ``folder``; when the block ends
    without an exception every file written there replaces its namesake in ``folder``
    (each file whole: an ``os.replace`` on one file system). Otherwise nothing in
    ``folder`` changes."""
    folder = Path(folder)
    tmp: Path | None = None
    try:
        with writing(folder):
            tmp = _new_folder(folder, f".{TMP_TAG}-")
        with writing(folder, tmp):
            yield tmp
        with writing(folder, tmp), _signals_deferred():
            for f in sorted(tmp.iterdir()):
                os.replace(f, folder / f.name)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _commit(tmp: Path, target: Path) -> None:
    """Rename ``tmp`` to ``target``, the earlier ``target`` (if any) out of the way first;
    SIGINT and SIGTERM wait until the names are settled."""
    old: Path | None = None
    try:
        with _signals_deferred():
            if target.is_symlink() or target.exists():
                if not target.is_dir() or not _replaceable(target):
                    check_output_folder(target)  # raises, saying why
                old = _new_folder(target.parent, _hidden_prefix(target, OLD_TAG))
                old.rmdir()  # a free name (a folder cannot replace a folder on Windows)
                os.replace(target, old)
                try:
                    os.replace(tmp, target)
                except BaseException:
                    os.replace(old, target)
                    old = None
                    raise
            else:
                os.replace(tmp, target)
    finally:
        if old is not None and old.is_symlink():  # the target was a link to a folder
            old.unlink()
        elif old is not None:
            shutil.rmtree(old, ignore_errors=True)


@contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM (those with Python handlers) until the block ends, then
    deliver them to their handlers. Only in the main thread, where handlers live."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if handler is None:  # installed outside Python: leave it
            continue
        previous[sig] = handler
        signal.signal(sig, lambda number, frame: caught.append(number))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for number in caught:
            signal.raise_signal(number)


def _new_folder(parent: Path, prefix: str) -> Path:
    """A new empty folder ``parent/<prefix><8 random hex digits>`` with the permissions
    a plain ``mkdir`` gives (``tempfile.mkdtemp`` would make it private to the user)."""
    for _ in range(100):
        path = parent / f"{prefix}{secrets.token_hex(4)}"
        try:
            os.mkdir(path)
        except FileExistsError:
            continue
        return path
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(parent / prefix))


def _replaceable(folder: Path) -> bool:
    """An empty folder or a hydronet result (it holds ``settings.json``, or the CSVs of a
    spectrum written before spectra had one)."""
    try:
        names = {entry.name for entry in os.scandir(folder)}
    except OSError:
        return False
    return not names or any(m in names for m in RESULT_MARKERS) or \
        all(m in names for m in LEGACY_MARKERS)


def _hidden_prefix(target: Path, tag: str) -> str:
    name = os.fsencode(target.name)[:PREFIX_NAME_BYTES].decode("utf-8", "ignore")
    return f".{name}.{tag}-"


def _pathconf(path: Path, name: str, default: int) -> int:
    try:
        return int(os.pathconf(path, name))
    except (OSError, ValueError, AttributeError):
        return default


def _read_only(path: Path) -> bool:
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        return False
