"""Output folders are written whole or not at all, and every file-system fault of
`surge`, `demo`, `spectrum` and `optimise` is one line naming the path and the cause.

The faults are made for real where the machine allows (a parent path that is a file, a
name of 300 bytes, a folder without write permission when not running as root) and
otherwise by making the write calls fail as the kernel would (os.mkdir raising EACCES or
EROFS; matplotlib, pandas and json writes raising ENOSPC after writing part of a file).
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import matplotlib.figure
import pandas as pd
import pytest

import hydronet
from hydronet import cli
from hydronet.cli import main

from .conftest import valve_line, write_inp
from .test_optimise_study import STUDY, write_study

ROOT = Path(__file__).resolve().parents[1]
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
DEAD_END = """
[JUNCTIONS]
J1  0  0
[RESERVOIRS]
R1  50
[PIPES]
P1  R1  J1  1200  300  0.05  0  Open
"""
# a study whose every evaluation fails (a closure of a link that does not exist)
FAILING_STUDY = STUDY.replace(
    '{ kind = "reservoir_step", node = "R_IN", at_s = 0.1, delta_m = 20.0 }',
    '{ kind = "close_valve", link = "NOPE", start_s = 0.1, duration_s = 0.1 }').replace(
    "samples = 5", "samples = 2").replace('tagged = "pilot-fcv-dn50"', 'links = ["VB"]')


def surge_args(folder: Path, out, *extra: str) -> list[str]:
    """A cheap surge run (1 s on the valve line, dt = 10 ms) writing to ``out``."""
    return ["surge", str(valve_line(folder)), "--close", "V1", "--start", "0.2",
            "--duration", "0.2", "--tend", "1", "--dt", "0.01", "--no-progress",
            "--out", str(out), *extra]


def leftovers(folder: Path) -> list[str]:
    """Temporary folders or files of a write left in ``folder``."""
    return sorted(p.name for p in folder.iterdir() if "hydronet-tmp" in p.name
                  or "hydronet-old" in p.name or p.name.startswith(".hydronet-"))


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def one_error_line(capsys) -> str:
    """The one error line on stderr (the run's own warnings, each one line starting
    'hydronet: warning:', may precede it: Net3's .inp controls that hydronet cannot act
    on are warned about)."""
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith("hydronet: warning: ")]
    assert len(lines) == 1, err
    assert lines[0].startswith("hydronet: error: "), err
    assert "Traceback" not in err
    return lines[0]


def writes_then_fails(code: int):
    """A stand-in for a file writer: writes a few bytes to its path, then fails with the
    OSError ``code`` as a full disk (ENOSPC) would."""
    def write(*args, **kwargs):
        path = next(a for a in args if isinstance(a, str | Path))
        Path(path).write_bytes(b"\x89PN")
        raise OSError(code, os.strerror(code), str(path))
    return write


# ------------------------------------------------------------------ atomic folders
def test_staged_folder_replaces_only_when_complete(tmp_path):
    """A body that raises leaves the earlier folder byte for byte and no temporary
    folder; a body that finishes replaces it (files of the earlier one do not survive)."""
    from hydronet.output_folders import staged_folder

    target = tmp_path / "res"
    with staged_folder(target) as tmp:
        (tmp / "settings.json").write_text("{}")
        (tmp / "a.txt").write_text("first")
    before = snapshot(target)
    with pytest.raises(RuntimeError), staged_folder(target) as tmp:
        (tmp / "settings.json").write_text("{}")
        (tmp / "a.txt").write_text("half")
        raise RuntimeError("stopped")
    assert snapshot(target) == before
    with staged_folder(target) as tmp:
        (tmp / "settings.json").write_text("{}")
        (tmp / "b.txt").write_text("second")
    assert sorted(snapshot(target)) == ["b.txt", "settings.json"]
    assert leftovers(tmp_path) == []


def test_rerun_replaces_results_and_marks_them_complete(tmp_path, capsys):
    """A second run into the same folder replaces it: the flow table of the first run
    (all links recorded) is gone after a run recording J1 only; settings.json says
    complete and lists the files there."""
    out = tmp_path / "run"
    assert main(surge_args(tmp_path, out)) == 0
    assert (out / "flow.parquet").exists()
    assert main(surge_args(tmp_path, out, "--record", "J1")) == 0
    saved = json.loads((out / "settings.json").read_text())
    assert saved["complete"] is True
    assert sorted(saved["files"] + ["settings.json"]) == sorted(p.name for p in out.iterdir())
    assert not (out / "flow.parquet").exists()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("writer", ["figure", "parquet", "settings"])
def test_full_disk_keeps_the_earlier_results(tmp_path, capsys, monkeypatch, writer):
    """The disk fills while the figures, a table or settings.json is written: one line,
    status 1, the earlier results untouched (no 0-byte png), no temporary folder."""
    out = tmp_path / "run"
    assert main(surge_args(tmp_path, out)) == 0
    before = snapshot(out)
    capsys.readouterr()
    target = {"figure": (matplotlib.figure.Figure, "savefig"),
              "parquet": (pd.DataFrame, "to_parquet"),
              "settings": (Path, "write_text")}[writer]
    original = getattr(*target)

    def write(self, *args, **kwargs):
        if writer == "settings" and self.name != "settings.json":
            return original(self, *args, **kwargs)
        return writes_then_fails(errno.ENOSPC)(*args if writer != "settings" else (self,))

    monkeypatch.setattr(*target, write)
    assert main(surge_args(tmp_path, out, "--dt", "0.005")) == 1
    line = one_error_line(capsys)
    assert str(out) in line and "No space left on device" in line
    assert snapshot(out) == before
    assert leftovers(tmp_path) == []


def test_interrupt_while_writing_keeps_the_earlier_results(tmp_path, capsys, monkeypatch):
    """Ctrl-C while a figure is half written: status 130, the earlier results intact."""
    out = tmp_path / "run"
    assert main(surge_args(tmp_path, out)) == 0
    before = snapshot(out)

    def interrupted(self, path, *args, **kwargs):
        Path(path).write_bytes(b"")
        raise KeyboardInterrupt

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", interrupted)
    assert main(surge_args(tmp_path, out, "--dt", "0.005")) == 130
    assert snapshot(out) == before
    assert leftovers(tmp_path) == []


SIGTERM_SCRIPT = """
import os, signal, sys
from pathlib import Path
import matplotlib.figure
from hydronet.cli import main

def terminated(self, path, *args, **kwargs):
    Path(path).write_bytes(b"")
    os.kill(os.getpid(), signal.SIGTERM)

if sys.argv[1] == "write":
    matplotlib.figure.Figure.savefig = terminated
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.skipif(not hasattr(signal, "SIGTERM") or os.name != "posix",
                    reason="needs POSIX signals")
def test_sigterm_while_writing_leaves_no_temporary_folder(tmp_path):
    """SIGTERM in the middle of writing (a process of its own): exit status 143, the
    earlier results intact and no temporary folder beside them (before, SIGTERM killed
    the process and left `.hydronet-*` folders)."""
    out = tmp_path / "run"
    script = tmp_path / "term.py"
    script.write_text(SIGTERM_SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    first = subprocess.run([sys.executable, str(script), "plain", *surge_args(tmp_path, out)],
                           env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    before = snapshot(out)
    run = subprocess.run([sys.executable, str(script), "write",
                          *surge_args(tmp_path, out, "--dt", "0.005")],
                         env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 143, run.stderr
    assert run.stderr.strip().splitlines()[-1] == "hydronet: terminated"
    assert snapshot(out) == before
    assert leftovers(tmp_path) == []


# ------------------------------------------------------------------ faults, one line each
def _deny(monkeypatch, folder: Path, code: int) -> None:
    """Creating anything inside ``folder`` fails with ``code`` (EACCES: no permission;
    EROFS: read-only file system). Without root, no permission is real (chmod)."""
    if code == errno.EACCES and not IS_ROOT:
        folder.chmod(0o500)
        return
    real_mkdir, real_open = os.mkdir, os.open

    def inside(path) -> bool:
        return Path(os.fsdecode(path)).parent == folder

    def mkdir(path, *args, **kwargs):
        if inside(path):
            raise OSError(code, os.strerror(code), os.fsdecode(path))
        return real_mkdir(path, *args, **kwargs)

    def open_(path, flags, *args, **kwargs):
        if inside(path) and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            raise OSError(code, os.strerror(code), os.fsdecode(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "mkdir", mkdir)
    monkeypatch.setattr(os, "open", open_)


def _full_disk(monkeypatch, tmp_path: Path, command: str) -> None:
    """The disk fills during the first write into ``tmp_path``: a figure (surge, demo,
    spectrum) or an evaluation record (optimise)."""
    if command != "optimise":
        monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                            lambda self, path, *a, **k: writes_then_fails(errno.ENOSPC)(path))
        return
    real_dump = json.dump

    def dump(obj, f, *args, **kwargs):
        if isinstance(obj, dict) and {"key", "status", "spec"} <= set(obj):  # a record
            f.write('{"key": ')
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_dump(obj, f, *args, **kwargs)

    monkeypatch.setattr(json, "dump", dump)


def _command(command: str, tmp_path: Path, out: Path, cluster: str | None) -> list[str]:
    if command == "surge":
        return surge_args(tmp_path, out)
    if command == "demo":
        return ["demo", "--no-progress", "--out", str(out)]
    if command == "spectrum":
        return ["spectrum", str(write_inp(tmp_path, "dead_end", DEAD_END)), "--at", "J1",
                "--fmax", "2", "--points", "50", "--out", str(out)]
    return ["optimise", str(write_study(tmp_path, FAILING_STUDY)), "--no-progress",
            "--out", str(out)] + (["--scheduler", cluster] if cluster else ["--workers", "1"])


FAULTS = {"parent is a file": "is a file, not a folder",
          "name too long": "longer than",
          "no permission": "ermission denied",
          "read-only": "ead-only file system",
          "disk full": "No space left on device"}


@pytest.fixture(scope="module")
def cluster():
    from dask.distributed import LocalCluster

    # the scheduler serves HTTP on port 8787 even without a dashboard: when another test
    # process's cluster holds the port, distributed warns on stderr, which this test reads
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        c = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                         dashboard_address=None)
    with c:
        yield c.scheduler_address


@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.parametrize("command", ["surge", "demo", "spectrum", "optimise"])
def test_output_fault_is_one_line(tmp_path, capsys, monkeypatch, request, command, fault):
    """Each output fault of each writing command: status 1, one line naming the path and
    the cause, nothing half-written and no temporary file left."""
    monkeypatch.setattr(cli, "DEMO_DURATION", 0.1, raising=False)  # the demo's path, not its 30 s
    monkeypatch.chdir(tmp_path)
    parent = tmp_path / "outputs"
    parent.mkdir()
    out = parent / "run"
    if fault == "parent is a file":
        parent.rmdir()
        parent.write_text("a file where the output's parent should be")
    elif fault == "name too long":
        out = parent / ("n" * 300)
    elif fault in ("no permission", "read-only"):
        _deny(monkeypatch, parent, errno.EACCES if fault == "no permission" else errno.EROFS)
    else:
        _full_disk(monkeypatch, tmp_path, command)
    needs_cluster = command == "optimise" and fault == "disk full"
    args = _command(command, tmp_path, out,
                    request.getfixturevalue("cluster") if needs_cluster else None)
    try:
        code = main(args)
    finally:
        if parent.is_dir():
            parent.chmod(0o755)
    assert code == 1
    line = one_error_line(capsys)
    assert FAULTS[fault] in line, line
    named = out if fault != "parent is a file" else parent
    assert str(named)[:60] in line, line
    if parent.is_dir():  # (no look-up of the over-long name: it would raise)
        assert leftovers(parent) == []
        if command != "optimise":
            assert out.name not in os.listdir(parent)
        elif out.name in os.listdir(parent) and (out / "evaluations").is_dir():
            assert [p.name for p in (out / "evaluations").iterdir()
                    if p.name.startswith(".tmp-")] == []


@pytest.mark.parametrize("command", ["surge", "demo", "spectrum", "optimise"])
def test_empty_out_is_refused(tmp_path, capsys, monkeypatch, command):
    """`--out ""` would be the working folder: refused in one line, nothing written."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cli, "DEMO_DURATION", 0.1, raising=False)
    args = _command(command, tmp_path, Path("x"), None)
    args[args.index("--out") + 1] = ""
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(args) == 1
    assert "output folder's name is empty" in one_error_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_folder_that_is_not_a_result_is_not_replaced(tmp_path, capsys):
    """An existing folder holding other files (no settings.json) is refused before the
    run, in one line, and its files are kept."""
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(surge_args(tmp_path, out)) == 1
    assert "not a hydronet result" in one_error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_unexpected_error_is_one_line(tmp_path, capsys, monkeypatch):
    """A bug inside a command still ends in one line (and status 1), not a traceback."""
    def broken(self, progress=False):
        raise RuntimeError("boom")

    monkeypatch.setattr(hydronet.Transient, "run", broken)
    assert main(surge_args(tmp_path, tmp_path / "run")) == 1
    line = one_error_line(capsys)
    assert "RuntimeError: boom" in line and "--traceback" in line
    assert not (tmp_path / "run").exists()


# ------------------------------------------------------------------ optimise
def test_study_without_a_successful_evaluation_fails(tmp_path, capsys, cluster):
    """Every evaluation failed: status 1 and one line saying so and where failures.csv is
    (the table is written)."""
    out = tmp_path / "study"
    code = main(["optimise", str(write_study(tmp_path, FAILING_STUDY)), "--out", str(out),
                 "--scheduler", cluster, "--no-progress"])
    assert code == 1
    line = one_error_line(capsys)
    assert "no evaluation" in line and str(out / "failures.csv") in line
    assert len(pd.read_csv(out / "failures.csv")) == 3
    assert leftovers(out) == []
