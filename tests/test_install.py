"""A regular install runs without writing into itself, so it uninstalls cleanly and a later
editable install is not shadowed.

The bug this guards against: numba's cache=True used to write its cache files into
``site-packages/hydronet/**/__pycache__``; ``pip uninstall`` left those folders, and the
empty ``site-packages/hydronet`` then imported as a namespace package in front of a later
``pip install -e`` (``AttributeError: module 'hydronet' has no attribute 'load'``).

Offline: the fresh virtual environment sees the running environment's packages through a
``.pth`` line pointing at a folder of links to them (every entry but hydronet's own and
the ``.pth`` files, so an outer install of hydronet, editable or not, stays invisible) and
pip builds without isolation (the build backend, setuptools and wheel, comes with the
``test`` extra). The first run compiles the kernels (about a minute, once).
"""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

import hydronet

REPOSITORY = Path(hydronet.__file__).resolve().parents[1]
# what a build of the repository reads (pyproject.toml's package-dir, readme and license)
BUILD_INPUTS = ("pyproject.toml", "README.md", "LICENSE", "hydronet", "networks", "components")


def _run(args: list[str], cwd: Path, env: dict[str, str]) -> str:
    """Run a command; return its stdout, or fail the test showing its whole output."""
    done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True)
    assert done.returncode == 0, (f"{' '.join(map(str, args))} exited {done.returncode}\n"
                                  f"{done.stdout}\n{done.stderr}")
    return done.stdout


def _copy_repository(target: Path) -> Path:
    """The repository's build inputs copied to ``target`` (pip's in-tree build writes
    build/ and *.egg-info there, not into the repository); links and __pycache__ left
    out (hydronet/networks and hydronet/components are links in a development tree)."""
    def skip(folder: str, names: list[str]) -> list[str]:
        return [n for n in names if n == "__pycache__" or os.path.islink(Path(folder, n))]

    target.mkdir()
    for name in BUILD_INPUTS:
        source = REPOSITORY / name
        if source.is_dir():
            shutil.copytree(source, target / name, ignore=skip)
        else:
            shutil.copy2(source, target / name)
    return target


def _dependencies_view(folder: Path) -> Path:
    """A folder of links to every entry of the running environment's site-packages
    except hydronet's own (package, metadata, editable hook) and the ``.pth`` files."""
    folder.mkdir()
    roots = [Path(p) for p in site.getsitepackages()]
    if site.ENABLE_USER_SITE:
        roots.append(Path(site.getusersitepackages()))
    for root in filter(Path.is_dir, roots):
        for entry in root.iterdir():
            name = entry.name.lower()
            if ("hydronet" in name or entry.suffix == ".pth"
                    or (folder / entry.name).exists()):
                continue
            (folder / entry.name).symlink_to(entry)
    return folder


def _files(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``folder`` (relative path -> size, modification time in ns)."""
    return {p.relative_to(folder).as_posix(): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in folder.rglob("*") if p.is_file()}


def test_install_runs_without_writing_into_itself_and_uninstalls_cleanly(tmp_path):
    """pip install . ; hydronet demo from another folder writes nothing into the installed
    package (the files there are exactly pip's RECORD) ; pip uninstall leaves no
    site-packages/hydronet ; pip install -e . then imports the full package."""
    repo = _copy_repository(tmp_path / "repo")
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp_path, dict(os.environ))
    python = venv / "bin" / "python"
    site_packages = Path(_run([str(python), "-c", "import sysconfig; "
                               "print(sysconfig.get_paths()['purelib'])"], tmp_path,
                              dict(os.environ)).strip())
    deps = _dependencies_view(tmp_path / "deps")
    (site_packages / "zz_running_environment.pth").write_text(f"{deps}\n")

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "HYDRONET_CACHE_DIR", "VIRTUAL_ENV", "PYTHONHOME")}
    env |= {"XDG_CACHE_HOME": str(tmp_path / "xdg"), "PIP_NO_INDEX": "1",
            "PIP_DISABLE_PIP_VERSION_CHECK": "1", "MPLBACKEND": "Agg"}
    pip = [str(python), "-m", "pip"]
    probe = ("import importlib.util as u; "
             "print(u.find_spec('hydronet') is None, u.find_spec('numba') is not None)")
    assert _run([str(python), "-c", probe], elsewhere, env).split() == ["True", "True"], (
        "the fresh environment must see the dependencies but no hydronet")

    _run(pip + ["install", "--no-deps", "--no-build-isolation", str(repo)], tmp_path, env)
    installed = site_packages / "hydronet"
    record = (site_packages / "hydronet-0.1.0.dist-info" / "RECORD").read_text()
    recorded = {line.split(",")[0] for line in record.splitlines()
                if line.startswith("hydronet/")}
    before = _files(installed)
    assert {f"hydronet/{name}" for name in before} == recorded

    out = elsewhere / "demo-out"
    _run([str(venv / "bin" / "hydronet"), "demo", "--out", str(out), "--no-progress"],
         elsewhere, env)
    assert (out / "settings.json").is_file()
    assert _files(installed) == before, "the run wrote into the installed package"
    assert list((tmp_path / "xdg" / "hydronet" / "numba").glob("*/*/*.nbi")), (
        "the compiled kernels were not cached in the per-user cache folder")

    _run(pip + ["uninstall", "-y", "hydronet"], tmp_path, env)
    assert not installed.exists(), "pip uninstall left site-packages/hydronet behind"

    _run(pip + ["install", "--no-deps", "--no-build-isolation", "-e", str(repo)], tmp_path,
         env)
    check = "import hydronet; print(hydronet.__file__); hydronet.load; print(hydronet.__version__)"
    where, version = _run([str(python), "-c", check], elsewhere, env).split()
    assert Path(where) == repo / "hydronet" / "__init__.py"
    assert version == hydronet.__version__
