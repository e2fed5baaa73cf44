"""Shared fixtures: small analytic networks written as EPANET .inp text."""

from __future__ import annotations

import importlib.resources
import re
import shutil
from pathlib import Path

import pytest

import hydronet
from hydronet.transient import kernels


def write_inp(folder: Path, name: str, body: str, units: str = "LPS",
              headloss: str = "D-W") -> Path:
    """Write an .inp with the given sections and an [OPTIONS] block; return its path."""
    path = folder / f"{name}.inp"
    path.write_text(f"[TITLE]\n{name}\n{body}\n[OPTIONS]\nUnits {units}\nHeadloss {headloss}\n"
                    "[END]\n")
    return path


def prv_branch_body(inlet: float = 150.0, setting: float = 105.5) -> str:
    """.inp sections of a pilot PRV on a short branch: reservoir R_UP at ``inlet`` m, 1 m
    of DN100, the PRV V (card pilot-prv-dn50) set to ``setting`` m, 1 m of DN100, a fixed
    demand of 11 L/s at J_D (ky10's ~@RV-5 duty)."""
    return f"""
[JUNCTIONS]
J_IN   0  0
J_OUT  0  0
J_D    0  11
[RESERVOIRS]
R_UP   {inlet}
[PIPES]
P_UP   R_UP   J_IN  1  100  0.05  0  Open
P_DN   J_OUT  J_D   1  100  0.05  0  Open
[VALVES]
V  J_IN  J_OUT  50  PRV  {setting}  0
[TAGS]
LINK  V  pilot-prv-dn50
"""


class _FirstAdvanceError(Exception):
    """Raised by :func:`first_advance_arguments`' probe with the call's arguments."""


def first_advance_arguments(sim: hydronet.Transient, monkeypatch) -> tuple:
    """The arguments ``sim.run()`` hands ``kernels.advance`` at its first call (step0,
    n_steps, dt, the Engine, err), without compiling or running anything: the kernel is
    replaced by a probe that stops the run there."""
    def probe(*args):
        raise _FirstAdvanceError(args)

    with monkeypatch.context() as m:
        m.setattr(kernels, "advance", probe)
        with pytest.raises(_FirstAdvanceError) as stopped:
            sim.run()
    return stopped.value.args[0]


def split_rig(folder: Path) -> Path:
    """The bundled Adelaide rig with its pipe split in two at a junction JM (mid-length):
    writes ``split.inp`` and its sidecar into ``folder``; returns the .inp's path."""
    text = bundled("adelaide_rig.inp").read_text()
    text = text.replace("JV    0     0", "JV    0     0\nJM    0     0")
    text = re.sub(r"(?m)^P1 .*$", "P1a   T1  JM  18.615  22.1  0.0015  0  Open\n"
                                  "P1b   JM  JV  18.615  22.1  0.0015  0  Open", text)
    (folder / "split.inp").write_text(text)
    shutil.copy(bundled("adelaide_rig.toml"), folder / "split.toml")
    return folder / "split.inp"


def pytest_configure(config):
    """Run with pytest-xdist workers (``-n N``), compile the transient kernels once, here
    in the controller before the workers start, so that every worker loads them from
    numba's cache instead of each compiling its own copy (``kernels.advance`` takes a
    minute or more of CPU from cold; ``tests/test_engine_types.py`` proves that every run
    hands it one type, so this one compile serves them all). Loads the cache in a few
    seconds when it is warm; nothing without workers."""
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", None):
        return
    import tempfile
    import warnings

    with tempfile.TemporaryDirectory() as folder:
        path = write_inp(Path(folder), "warm", """
[JUNCTIONS]
J1  0  5
[RESERVOIRS]
R1  100
[PIPES]
P1  R1  J1  100  300  0.05  0  Open
""")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            hydronet.Transient(hydronet.load(path), dt=0.01, duration=0.05).run()


def bundled(name: str) -> Path:
    """Path of a network shipped with hydronet."""
    return Path(str(importlib.resources.files("hydronet.networks") / name))


@pytest.fixture(scope="session")
def net3():
    return hydronet.load(bundled("Net3.inp"))


@pytest.fixture(scope="session")
def ky10():
    return hydronet.load(bundled("ky10.inp"))


def valve_line(folder: Path, length: float = 1000.0, diameter: float = 0.5,
               flow_head: float = 10.0, roughness: float = 0.05, minor: float = 0.0,
               name: str = "valve_line", headloss: str = "D-W") -> Path:
    """Reservoir R1 (head 100 m) - pipe P1 - junction J1 - valve V1 (TCV) - reservoir R2.

    The valve's loss coefficient takes most of the ``flow_head`` drop R1 -> R2.
    ``roughness`` is in mm (D-W) or the Hazen–Williams C (H-W).
    """
    body = f"""
[JUNCTIONS]
J1  0  0
[RESERVOIRS]
R1  100
R2  {100.0 - flow_head}
[PIPES]
P1  R1  J1  {length}  {diameter * 1000}  {roughness}  {minor}  Open
[VALVES]
V1  J1  R2  {diameter * 1000}  TCV  20  0
"""
    return write_inp(folder, name, body, headloss=headloss)
