"""Where hydronet's compiled (numba) kernels are cached, and when they are compiled anew.

The transient engine's kernels (``hydronet.transient.kernels``) and the element laws they
call (``hydronet.elements``) are numba functions with ``cache=True``. Left to itself numba
writes its cache next to the sources, into ``hydronet/**/__pycache__``. For an installed
package that is inside ``site-packages``: ``pip uninstall`` leaves those folders behind
and the empty ``site-packages/hydronet`` left over then shadows a later editable install
(it imports as an empty namespace package). And numba checks only the source file of the
function it compiled, so an edited law in ``hydronet/elements`` would run as its old
compiled copy inside a kernel cached before the edit.

:func:`bind_kernels` (called first thing by ``hydronet/__init__.py``) fixes both:

* **Where.** The cache lives in a per-user folder, never in the package::

      $HYDRONET_CACHE_DIR/numba/<key>/            if HYDRONET_CACHE_DIR is set
      $XDG_CACHE_HOME/hydronet/numba/<key>/       else, if XDG_CACHE_HOME is set
      ~/.cache/hydronet/numba/<key>/              else

  If that folder cannot be written, ``<tmp>/hydronet-<uid>/numba/<key>/`` is used (a
  folder of the user's own, mode 0700; if it exists but belongs to someone else or others
  may write to it, a fresh private temporary folder instead — numba's cache holds code that
  is loaded and run, so it is never taken from a folder others can write).
* **When.** ``<key>`` (``py3.11-numba0.68.1-<16 hex digits>``) is a SHA-256 of the Python
  and numba versions and of the source of every module the compiled kernels can reach:
  all ``.py`` files of ``hydronet/elements/`` and ``hydronet/transient/`` and
  ``hydronet/units.py`` (whose constants numba freezes into the machine code). Any edit
  to one of them gives a new key, hence an empty cache folder and a fresh compile on the
  next run, with no manual step. Hashing these 19 files costs about 1 ms per import.
  (A cached numba function outside those folders would be neither bound nor hashed:
  ``tests/test_compile_cache.py`` fails if one appears.)
* **Pruning.** The key folders used most recently (by modification time, refreshed on
  every import) are kept, :data:`KEEP_KEYS` of them; older ones are deleted once they have
  not been used for :data:`GRACE_SECONDS` (so a long run still using an older key keeps
  its folder).

How: numba picks a function's cache folder once, when the decorator runs
(``Dispatcher.enable_caching`` builds the function's cache, whose locator is the first of
``numba.core.caching._CacheImpl._locator_classes`` that accepts the function; the first
one, ``UserProvidedCacheLocator``, is used whenever ``numba.core.config.CACHE_DIR`` is
set). Setting the environment variable ``NUMBA_CACHE_DIR`` would be too late once numba is
imported (its config is read at import), so :func:`bind_kernels` sets
``numba.core.config.CACHE_DIR`` itself while it imports every module of
``hydronet.elements`` and ``hydronet.transient``, then restores the previous value: other
numba users in the same process (and a ``NUMBA_CACHE_DIR`` of the user's) are unaffected.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import os
import pkgutil
import re
import shutil
import stat
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numba
from numba.core import config as numba_config

PACKAGE_DIR = Path(__file__).resolve().parent
KERNEL_PACKAGES = ("elements", "transient")  # every module of these is imported and hashed
KERNEL_FILES = ("units.py",)  # further modules whose constants the kernels freeze in
KEEP_KEYS = 4  # key folders kept however old
GRACE_SECONDS = 3600.0  # s: a key folder used this recently is never pruned
ENV_CACHE_DIR = "HYDRONET_CACHE_DIR"
KEY_PATTERN = re.compile(r"^py\d+\.\d+-numba[0-9A-Za-z.+_-]+-[0-9a-f]{16}$")


def kernel_sources(package_dir: Path = PACKAGE_DIR) -> list[Path]:
    """The source files [paths] whose content decides the compiled kernels, sorted."""
    files = [package_dir / name for name in KERNEL_FILES]
    for sub in KERNEL_PACKAGES:
        files.extend((package_dir / sub).glob("*.py"))
    return sorted(files)


def source_key(package_dir: Path = PACKAGE_DIR) -> str:
    """Name of the cache folder of this exact set of kernel sources, Python and numba.

    ``py<major>.<minor>-numba<version>-<first 16 hex digits of a SHA-256>`` over the
    versions and each source file's path (relative to the package) and bytes."""
    digest = hashlib.sha256()
    digest.update(f"{sys.version}\0{numba.__version__}\0".encode())
    for path in kernel_sources(package_dir):
        digest.update(path.relative_to(package_dir).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    python = f"{sys.version_info.major}.{sys.version_info.minor}"
    return f"py{python}-numba{numba.__version__}-{digest.hexdigest()[:16]}"


def cache_root() -> Path:
    """hydronet's per-user cache folder (not created): ``$HYDRONET_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/hydronet``, else ``~/.cache/hydronet``."""
    if os.environ.get(ENV_CACHE_DIR):
        return Path(os.environ[ENV_CACHE_DIR]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "hydronet"


def _writable_folder(path: Path) -> bool:
    """Create ``path`` if needed and check a file can be written in it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _private_temp_root() -> Path:
    """``<tmp>/hydronet-<uid>``, created mode 0700 and checked to be the user's alone; a
    fresh ``mkdtemp`` folder if it is not."""
    uid = os.getuid() if hasattr(os, "getuid") else None
    root = Path(tempfile.gettempdir()) / f"hydronet-{uid if uid is not None else 'user'}"
    try:
        root.mkdir(mode=0o700, exist_ok=True)
        info = root.lstat()
        private = (stat.S_ISDIR(info.st_mode)
                   and (uid is None or info.st_uid == uid)
                   and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH))
    except OSError:
        private = False
    return root if private else Path(tempfile.mkdtemp(prefix="hydronet-"))


def kernel_cache_dir(package_dir: Path = PACKAGE_DIR) -> Path:
    """The folder numba caches hydronet's kernels in (created, writable): ``numba/<key>``
    under :func:`cache_root`, or under a private temporary folder if that is not
    writable. Its modification time is refreshed (it marks the key as in use)."""
    key = source_key(package_dir)
    folder = cache_root() / "numba" / key
    if not _writable_folder(folder):
        folder = _private_temp_root() / "numba" / key
        if not _writable_folder(folder):
            folder = Path(tempfile.mkdtemp(prefix="hydronet-numba-"))
    with contextlib.suppress(OSError):
        os.utime(folder)
    return folder


def prune(keys_folder: Path, keep: int = KEEP_KEYS, grace: float = GRACE_SECONDS,
          now: float | None = None) -> list[Path]:
    """Delete old key folders in ``keys_folder`` (only names of the form
    :data:`KEY_PATTERN`): all but the ``keep`` most recently used, and of those only the
    ones unused for more than ``grace`` seconds. Returns the folders deleted."""
    now = time.time() if now is None else now
    try:
        entries = [p for p in keys_folder.iterdir()
                   if KEY_PATTERN.match(p.name) and p.is_dir() and not p.is_symlink()]
        aged = sorted(((p.stat().st_mtime, p) for p in entries), reverse=True)
    except OSError:
        return []
    deleted = []
    for mtime, path in aged[keep:]:
        if now - mtime > grace:
            shutil.rmtree(path, ignore_errors=True)
            deleted.append(path)
    return deleted


@contextlib.contextmanager
def numba_cache_at(folder: Path) -> Iterator[None]:
    """Within the block, numba functions decorated with ``cache=True`` cache in ``folder``
    (``numba.core.config.CACHE_DIR``, read when the decorator runs); restored after."""
    previous = numba_config.CACHE_DIR
    numba_config.CACHE_DIR = str(folder)
    try:
        yield
    finally:
        numba_config.CACHE_DIR = previous


def bind_kernels() -> Path:
    """Import every module of ``hydronet.elements`` and ``hydronet.transient`` with numba's
    cache pointed at :func:`kernel_cache_dir`, prune old key folders, and return the
    folder. Compiles nothing (numba compiles on first call). Call it before anything
    else imports those modules; later calls only re-run the pruning."""
    folder = kernel_cache_dir()
    with numba_cache_at(folder):
        for sub in KERNEL_PACKAGES:
            package = importlib.import_module(f"hydronet.{sub}")
            for module in pkgutil.iter_modules(package.__path__):
                importlib.import_module(f"hydronet.{sub}.{module.name}")
    prune(folder.parent)
    return folder
