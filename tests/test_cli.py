"""The command line, end to end: results, settings and figures land in the folder."""

import json

import pandas as pd

from hydronet.cli import main

from .conftest import bundled, valve_line
from .test_stability import UNSTABLE_DESIGN


def test_surge_writes_results_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["surge", str(valve_line(tmp_path)), "--close", "V1", "--start", "0.5",
                 "--duration", "0.2", "--tend", "3", "--dt", "0.002", "--out", str(out),
                 "--no-progress"])
    assert code == 0
    for name in ("head", "flow", "envelope", "pipe_envelope"):
        assert (out / f"{name}.parquet").exists()
    assert (out / "heads.png").stat().st_size > 10_000
    assert (out / "envelope.png").stat().st_size > 10_000
    saved = json.loads((out / "settings.json").read_text())
    assert saved["settings"]["events"][0]["event"] == "close_valve"
    assert saved["stats"]["n_steps"] == 1500
    head = pd.read_parquet(out / "head.parquet")
    assert head["J1"].max() > head["J1"].iloc[0] + 10.0
    assert "max pressure" in capsys.readouterr().out


def test_info(tmp_path, capsys):
    assert main(["info", str(valve_line(tmp_path))]) == 0
    text = capsys.readouterr().out
    assert "pipes 1" in text and "grid: dt =" in text


def test_demo_runs_on_bundled_network(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--no-progress"]) == 0
    env = pd.read_parquet(out / "envelope.parquet")
    assert len(env) == 97  # Net3's nodes
    assert (env["head_max"] - env["head_min"]).max() > 10.0


def test_stability_command(tmp_path, capsys):
    """`hydronet stability NET --valve V`: the verdict, the poles, and exit status 0 when
    stable (the card on its line), 3 when not, 1 with one line for a link without a pilot
    card."""
    line = str(bundled("regulating_line.inp"))
    assert main(["stability", line, "--valve", "V_PILOT"]) == 0
    out = capsys.readouterr().out
    assert "stable" in out and "pole" in out
    assert main(["stability", line, "--valve", "V_BALL"]) == 1
    assert "V_BALL" in capsys.readouterr().err
    # the first calibration (tests/test_stability.py): unstable on the line -> status 3
    unstable = tmp_path / "line.inp"
    unstable.write_text(bundled("regulating_line.inp").read_text())
    (tmp_path / "line.toml").write_text(
        bundled("regulating_line.toml").read_text() + "\n[valves.V_PILOT]\n" + "\n".join(
            f"{k} = {v}" for k, v in UNSTABLE_DESIGN.items()) + "\n")
    assert main(["stability", str(unstable), "--valve", "V_PILOT"]) == 3
    assert "UNSTABLE" in capsys.readouterr().out
