"""hydronet's numba cache: per user, outside the package, keyed on the kernels' sources.

The end-to-end test copies the package, runs a tiny transient, edits a law in the copy
(``hydronet/elements/junction.py``, which the kernel calls from another module), runs it
again and sees the new law; numba's own cache alone would have rerun the old compiled
copy and would have written into the package. It compiles the kernels twice (once per
source state, about a minute in all).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest
from numba.core.dispatcher import Dispatcher

import hydronet
from hydronet import compile_cache

from .conftest import write_inp

PACKAGE = Path(hydronet.__file__).resolve().parent
# the junction law the transient kernel calls for a junction with a fixed demand
LAW = "        return z + c / s\n"
EDITED_LAW = "        return z + c / s + 0.5\n"  # every junction head 0.5 m higher


def _copy_package(target: Path) -> Path:
    """hydronet's sources copied into ``target/hydronet`` (no __pycache__); returns it."""
    shutil.copytree(PACKAGE, target / "hydronet",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    return target / "hydronet"


def _files(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``folder`` (relative path -> size, modification time in ns)."""
    return {p.relative_to(folder).as_posix(): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in folder.rglob("*") if p.is_file()}


def test_every_cached_kernel_is_cached_outside_the_package_under_the_hashed_key():
    """Every cache=True numba function of hydronet caches in the per-user key folder, and
    lives in a module whose source the key hashes (else an edit to it would be missed)."""
    hashed = set(compile_cache.kernel_sources())
    folder = compile_cache.kernel_cache_dir()
    found = 0
    for path in sorted(PACKAGE.rglob("*.py")):
        if "numba" not in path.read_text():
            continue
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        module = __import__(name, fromlist=["_"])
        for obj in vars(module).values():
            if (isinstance(obj, Dispatcher) and obj.stats.cache_path is not None
                    and obj.py_func.__module__ == name):  # cache=True, defined here
                found += 1
                assert path in hashed, f"{name} holds cached kernels but is not hashed"
                cache_path = Path(obj.stats.cache_path)
                assert cache_path.is_relative_to(folder), f"{name}.{obj.__name__}: {cache_path}"
    assert found > 40  # the element laws and the kernels (about 50 today)


def test_key_changes_with_any_kernel_source_and_only_with_them(tmp_path):
    """A one-character edit in an element law or in units.py gives a new key; an edit
    outside the hashed sources (the CLI) does not."""
    copy = _copy_package(tmp_path)
    key = compile_cache.source_key(copy)
    assert key == compile_cache.source_key(PACKAGE)  # content, not location
    assert compile_cache.KEY_PATTERN.match(key)
    cli = copy / "cli.py"
    cli.write_text(cli.read_text() + "\n# edited\n")
    assert compile_cache.source_key(copy) == key
    for name in ("elements/junction.py", "units.py", "transient/kernels.py"):
        source = copy / name
        original = source.read_text()
        source.write_text(original + "#")
        assert compile_cache.source_key(copy) != key, name
        source.write_text(original)
    assert compile_cache.source_key(copy) == key


def test_cache_root_follows_the_environment(monkeypatch, tmp_path):
    """HYDRONET_CACHE_DIR first, then $XDG_CACHE_HOME/hydronet, then ~/.cache/hydronet."""
    monkeypatch.setenv("HYDRONET_CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compile_cache.cache_root() == tmp_path / "mine"
    monkeypatch.delenv("HYDRONET_CACHE_DIR")
    assert compile_cache.cache_root() == tmp_path / "xdg" / "hydronet"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert compile_cache.cache_root() == tmp_path / "home" / ".cache" / "hydronet"


def test_unwritable_cache_root_falls_back_to_a_private_temporary_folder(monkeypatch,
                                                                         tmp_path):
    """A cache root that cannot be created (a path through a regular file) gives
    <tmp>/hydronet-<uid>/numba/<key>, made mode 0700."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("HYDRONET_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    folder = compile_cache.kernel_cache_dir()
    assert folder.name == compile_cache.source_key()
    assert folder.parent.parent == tmp_path / "tmp" / f"hydronet-{os.getuid()}"
    assert folder.parent.parent.stat().st_mode & 0o777 == 0o700
    assert folder.is_dir()


def test_a_temporary_folder_others_can_write_is_not_used(monkeypatch, tmp_path):
    """If <tmp>/hydronet-<uid> exists writable by others, a fresh private folder is used
    instead (numba's cache holds code that is loaded and run)."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    shared = tmp_path / f"hydronet-{os.getuid()}"
    shared.mkdir()
    shared.chmod(0o777)
    root = compile_cache._private_temp_root()
    assert root != shared and root.parent == tmp_path and root.stat().st_mode & 0o077 == 0


def test_prune_keeps_the_recent_keys_and_nothing_else_is_touched(tmp_path):
    """Of six key folders the four most recently used stay; of the other two only the one
    unused for longer than the grace period goes; names not of the key form stay."""
    now = 1.0e9
    keys = [f"py3.11-numba0.68.1-{i:016x}" for i in range(6)]
    for age, key in enumerate(keys):  # keys[0] used most recently
        (tmp_path / key / "sub").mkdir(parents=True)
        os.utime(tmp_path / key, (now - 600.0 * age, now - 600.0 * age))
    os.utime(tmp_path / keys[5], (now - 7200.0, now - 7200.0))
    (tmp_path / "notes").mkdir()
    os.utime(tmp_path / "notes", (0.0, 0.0))
    deleted = compile_cache.prune(tmp_path, keep=4, grace=3600.0, now=now)
    assert deleted == [tmp_path / keys[5]]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(keys[:5] + ["notes"])


RUN = textwrap.dedent("""
    import json, sys
    import hydronet
    from hydronet.transient import kernels
    net = hydronet.load(sys.argv[1])
    res = hydronet.Transient(net, dt=0.01, duration=0.05).run()
    print(json.dumps({"head": res.head["J1"].tolist(),
                      "cache": kernels.advance.stats.cache_path}))
""")


def _run_copy(root: Path, inp: Path, cache: Path) -> dict:
    """Run the tiny transient on the package copy under ``root`` in a fresh interpreter
    (no bytecode written, so any new file in the copy would be numba's)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env |= {"PYTHONPATH": str(root), "HYDRONET_CACHE_DIR": str(cache),
            "PYTHONDONTWRITEBYTECODE": "1"}
    done = subprocess.run([sys.executable, "-c", RUN, str(inp)], cwd=inp.parent, env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_an_edited_law_takes_effect_on_the_next_run(tmp_path):
    """Reservoir (100 m) - 1000 m pipe - junction J1 drawing 5 L/s, no event: J1 stays at
    its steady head. With the junction law edited to return 0.5 m more, the next run shows
    J1 0.5 m higher from its first step (to 1e-9 m: the pipe's characteristic at the first
    step comes from the same steady state), and nothing is written into the package."""
    root = tmp_path / "copy"
    copy = _copy_package(root)
    cache = tmp_path / "cache"
    inp = write_inp(tmp_path, "line", """
[JUNCTIONS]
J1  0  5
[RESERVOIRS]
R1  100
[PIPES]
P1  R1  J1  1000  300  0.05  0  Open
""")
    files = _files(copy)
    before = _run_copy(root, inp, cache)
    assert Path(before["cache"]).is_relative_to(cache)
    assert _files(copy) == files, "the first run wrote into the package"
    head = before["head"]
    assert max(head) - min(head) < 1e-9  # steady: nothing happens

    junction = copy / "elements" / "junction.py"
    text = junction.read_text()
    assert text.count(LAW) == 1, "the junction law this test edits has changed"
    junction.write_text(text.replace(LAW, EDITED_LAW))
    files = _files(copy)
    after = _run_copy(root, inp, cache)
    assert after["cache"] != before["cache"]
    assert _files(copy) == files, "the second run wrote into the package"
    assert after["head"][0] == pytest.approx(head[0], abs=1e-9)  # steady state: not a kernel
    assert after["head"][1] - head[1] == pytest.approx(0.5, abs=1e-9)
    keys = [p.name for p in (cache / "numba").iterdir()]
    assert len(keys) == 2 and all(re.match(compile_cache.KEY_PATTERN, k) for k in keys)
