"""Fuzz: mutated inputs end in a clean HydronetError or in a finite result, never in another
exception, a traceback, NaN output, a stray scratch file or a hang.

A seeded generator mutates small bundled networks and a tiny hand-written one (deleted
and truncated sections, garbage and non-finite numbers, duplicate and missing ids,
binary bytes, CRLF and CR line ends, swapped tokens), their sidecars, component cards and
a study file. Each .inp case runs through ``hydronet.load``, the steady state, the CLI
``info`` and a short surge (0.05-0.2 s: the Python API for every case that loads, the
CLI ``surge`` for every fifth); cards through ``load_card`` and ``catalogue``; studies
through ``load_study``. Cases run in a small pool of worker processes (spawned, so no
state leaks between them and the test process), each case with a timeout after which its
worker is killed (numba code cannot be interrupted by a signal from inside) and
replaced. Set HYDRONET_FUZZ_DUMP=<folder> to write the failing cases' files there.
"""

from __future__ import annotations

import contextlib
import io
import math
import multiprocessing
import os
import random
import re
import shutil
import sys
import tempfile
import time
import traceback
from multiprocessing.connection import wait
from pathlib import Path

from .conftest import bundled

SEED = 20_240_611
WORKERS = 2
CASE_TIMEOUT = 60.0  # s per case (a clean case takes well under a second)
START_TIMEOUT = 600.0  # s for a worker to import hydronet and warm numba's cache
COUNTS = {"inp": 215, "sidecar": 45, "card": 25, "study": 35}  # 320 cases

TINY = """[TITLE]
tiny fuzz network: a pump, a valve, a check-valve pipe, a tank and a tagged device

[JUNCTIONS]
;ID  Elev  Demand  Pattern
J1   0     0
J2   5     5       PAT1
J3   5     0
J4   2     3

[RESERVOIRS]
;ID  Head
R1   20

[TANKS]
;ID  Elev  Init  Min  Max  Diam  MinVol
T1   30    5     1    10   8     0

[PIPES]
;ID  Node1  Node2  Length  Diam  Rough  Minor  Status
P1   J1     J2     300     200   0.05   0      Open
P2   J3     T1     200     150   0.05   0      Open
P3   J2     J4     150     100   0.05   0      CV

[PUMPS]
PU1  R1  J1  HEAD C1

[VALVES]
V1   J2  J3  150  TCV  5  0

[CURVES]
C1   20  45

[PATTERNS]
PAT1  1.0  1.2  0.8

[TAGS]
NODE  J4  surge-tank-standpipe

[OPTIONS]
Units      LPS
Headloss   D-W

[END]
"""
TINY_SIDECAR = """[wave_speed]
default = 1100.0
P1 = 1250.0

[pumps.PU1]
inertia_kg_m2 = 2.0
rated_speed_rpm = 1480.0
efficiency = 0.75

[valves.V1]
card = "globe-linear"
stroke_time_s = 5.0

[devices.J4]
area_m2 = 2.0
"""
STUDY = """name = "fuzz"
seed = 1
network = "regulating_line.inp"
card = "pilot-fcv-dn50"
setpoint_t_per_h = 30.0

[locations]
links = ["V_PILOT"]

[variables.K1_N_per_mm]
key = "main_spring_stiffness_N_per_m"
low = 11.2
high = 13.2
unit = "N/mm"

[[scenarios]]
name = "stable"
kind = "steady"
reservoir_pressure_MPa = { R_IN = 0.7 }

[[scenarios]]
name = "step"
kind = "transient"
duration_s = 1.0
dt_s = 0.001
events = [{ kind = "reservoir_step", node = "R_IN", at_s = 0.2, to_MPa = 1.6 }]

[objectives]
names = ["response_time_s", "peak_flow_t_per_h", "flow_error_t_per_h"]

[constraints]
pipe_rating_MPa = 2.5

[doe]
samples = 5

[surrogate]
name = "mean"

[optimiser]
name = "nsga2"
population = 10
generations = 2

[verification]
front_points = 2
max_rounds = 1
"""
NUMBERS = ["nan", "NaN", "inf", "-inf", "1e309", "-1e309", "abc", "1e-320", "0", "-0", "-1",
           "1e30", "-1e30", "0x10", "1,5", "--1", "1e", "٣", "9" * 40, ".", "+"]
TOML_VALUES = ['"text"', "true", "[1, 2]", "{ a = 1 }", "nan", "inf", "-inf", "-1.0", "0",
               "1e308", "12", '"1200"', "[]", "9223372036854775807", '"gate-wedge"',
               '["J1"]', '""']
BINARY = [b"\x00", b"\xff\xfe", b"\x1b[31m", b"\x7f\x80", b"\r", "é".encode("latin-1")]


# ---------------------------------------------------------------- the generator
def make_cases(seed: int = SEED) -> list[dict]:
    """The fuzz cases: dicts with ``id``, ``kind``, ``what`` (the mutations, for a
    reproducer), ``files`` (name -> bytes) and ``entry`` (the file to run)."""
    rng = random.Random(seed)
    bases = _bases()
    cases = []
    for i in range(COUNTS["inp"]):
        name, text, side = rng.choice(bases)
        mutations = []
        for _ in range(rng.choice((1, 1, 2, 3))):
            op = rng.choice(INP_MUTATIONS)
            text = op(rng, text)
            mutations.append(op.__name__)
        files = {f"{name}.inp": _encode(rng, text)}
        if side is not None:
            files[f"{name}.toml"] = side.encode()
        cases.append(dict(kind="inp", what=f"{name}.inp: {', '.join(mutations)}",
                          files=files, entry=f"{name}.inp", cli_surge=i % 5 == 0))
    sidecars = [(n, t, s) for n, t, s in bases if s is not None]
    for _ in range(COUNTS["sidecar"]):
        name, text, side = rng.choice(sidecars)
        mutations = []
        for _ in range(rng.choice((1, 1, 2))):
            op = rng.choice(TOML_MUTATIONS)
            side = op(rng, side)
            mutations.append(op.__name__)
        cases.append(dict(kind="inp", what=f"{name}.toml: {', '.join(mutations)}",
                          files={f"{name}.inp": text.encode(), f"{name}.toml": _encode(rng, side)},
                          entry=f"{name}.inp", cli_surge=False))
    cards = sorted(Path(str(bundled("Net1.inp").parent.parent / "components")).glob("*.toml"))
    for _ in range(COUNTS["card"]):
        path = rng.choice(cards)
        text, mutations = path.read_text(), []
        for _ in range(rng.choice((1, 2))):
            op = rng.choice(TOML_MUTATIONS)
            text = op(rng, text)
            mutations.append(op.__name__)
        cases.append(dict(kind="card", what=f"{path.name}: {', '.join(mutations)}",
                          files={path.name: _encode(rng, text)}, entry=path.name))
    for _ in range(COUNTS["study"]):
        text, mutations = STUDY, []
        for _ in range(rng.choice((1, 1, 2))):
            op = rng.choice(TOML_MUTATIONS)
            text = op(rng, text)
            mutations.append(op.__name__)
        cases.append(dict(kind="study", what=f"study.toml: {', '.join(mutations)}",
                          files={"study.toml": _encode(rng, text)}, entry="study.toml"))
    for number, case in enumerate(cases):
        case["id"] = number
    return cases


def _bases() -> list[tuple[str, str, str | None]]:
    """(name, .inp text, sidecar text or None) of the networks the mutations start from."""
    out = [("tiny", TINY, TINY_SIDECAR), ("tiny", TINY, None)]
    for name in ("Net1", "adelaide_rig", "regulating_line"):
        side = bundled(f"{name}.toml")
        out.append((name, bundled(f"{name}.inp").read_text(),
                    side.read_text() if side.is_file() else None))
    return out


def _encode(rng: random.Random, text: str) -> bytes:
    """UTF-8 bytes, now and then with CRLF or CR line ends or binary bytes put in."""
    roll = rng.random()
    if roll < 0.08:
        text = text.replace("\n", "\r\n")
    elif roll < 0.12:
        text = text.replace("\n", "\r")
    data = text.encode("utf-8")
    if rng.random() < 0.06:
        at = rng.randrange(len(data) + 1)
        data = data[:at] + rng.choice(BINARY) + data[at:]
    return data


def _lines(text: str) -> list[str]:
    return text.split("\n")


def _data_lines(lines: list[str]) -> list[int]:
    """Indices of data lines (not blank, comment or [header])."""
    return [i for i, line in enumerate(lines)
            if line.strip() and not line.strip().startswith((";", "["))]


def delete_section(rng, text):
    heads = [m.start() for m in re.finditer(r"(?m)^\[", text)]
    if not heads:
        return text
    k = rng.randrange(len(heads))
    end = heads[k + 1] if k + 1 < len(heads) else len(text)
    return text[:heads[k]] + text[end:]


def truncate(rng, text):
    return text[:rng.randrange(len(text) + 1)]


def garbage_number(rng, text):
    spots = [m.span() for m in re.finditer(r"(?<![\w.])-?\d+(\.\d*)?(e-?\d+)?(?![\w.])", text)]
    if not spots:
        return text
    a, b = rng.choice(spots)
    return text[:a] + rng.choice(NUMBERS) + text[b:]


def scale_number(rng, text):
    """A number scaled into an extreme but valid-looking value (x 1e-6 ... 1e6, or -1)."""
    spots = [m for m in re.finditer(r"(?<![\w.])-?\d+(\.\d*)?(e-?\d+)?(?![\w.])", text)]
    if not spots:
        return text
    m = rng.choice(spots)
    value = float(m.group()) * rng.choice((1e-6, 1e-3, 0.1, 10.0, 1e3, 1e6, -1.0))
    return text[:m.start()] + f"{value:g}" + text[m.end():]


def duplicate_line(rng, text):
    lines = _lines(text)
    rows = _data_lines(lines)
    if rows:
        i = rng.choice(rows)
        lines.insert(rng.randrange(len(lines) + 1), lines[i])
    return "\n".join(lines)


def delete_line(rng, text):
    lines = _lines(text)
    rows = _data_lines(lines)
    if rows:
        del lines[rng.choice(rows)]
    return "\n".join(lines)


def swap_tokens(rng, text):
    lines = _lines(text)
    rows = [i for i in _data_lines(lines) if len(lines[i].split()) >= 2]
    if rows:
        i = rng.choice(rows)
        tokens = lines[i].split()
        a, b = rng.sample(range(len(tokens)), 2)
        tokens[a], tokens[b] = tokens[b], tokens[a]
        lines[i] = "  ".join(tokens)
    return "\n".join(lines)


def rename_id(rng, text):
    lines = _lines(text)
    rows = _data_lines(lines)
    if rows:
        i = rng.choice(rows)
        tokens = lines[i].split()
        tokens[0] = rng.choice(["X" * 40, "J1", "R1", "ünï", "a;b", "10", "P1", "[X]", "V1"])
        lines[i] = "  ".join(tokens)
    return "\n".join(lines)


def drop_field(rng, text):
    lines = _lines(text)
    rows = [i for i in _data_lines(lines) if len(lines[i].split()) >= 2]
    if rows:
        i = rng.choice(rows)
        tokens = lines[i].split()
        del tokens[rng.randrange(1, len(tokens))]
        lines[i] = "  ".join(tokens)
    return "\n".join(lines)


def garbage_header(rng, text):
    heads = [m.span() for m in re.finditer(r"(?m)^\[[A-Z]+\]", text)]
    if not heads:
        return text
    a, b = rng.choice(heads)
    return text[:a] + rng.choice(["[JUNK]", "[PIPE]", "[ pipes ]", "[OPTIONS", "PIPES]",
                                  "[TAGS]", "[END]"]) + text[b:]


def shuffle_sections(rng, text):
    parts = re.split(r"(?m)^(?=\[)", text)
    head, rest = parts[0], parts[1:]
    rng.shuffle(rest)
    return head + "".join(rest)


INP_MUTATIONS = (delete_section, truncate, garbage_number, garbage_number, scale_number,
                 scale_number, scale_number, duplicate_line, delete_line, swap_tokens,
                 rename_id, drop_field, garbage_header, shuffle_sections)


def typo_key(rng, text):
    lines = _lines(text)
    rows = [i for i, line in enumerate(lines) if re.match(r"\s*[\w.]+\s*=", line)]
    if not rows:
        return text
    i = rng.choice(rows)
    key, rest = lines[i].split("=", 1)
    key = key.strip()
    j = rng.randrange(len(key))
    key = key[:j] + key[j + 1:] if rng.random() < 0.5 else key[:j] + "x" + key[j:]
    lines[i] = f"{key or 'k'} ={rest}"
    return "\n".join(lines)


def bad_value(rng, text):
    lines = _lines(text)
    rows = [i for i, line in enumerate(lines) if re.match(r"\s*[\w.]+\s*=", line)]
    if not rows:
        return text
    i = rng.choice(rows)
    key = lines[i].split("=", 1)[0]
    lines[i] = f"{key}= {rng.choice(TOML_VALUES)}"
    return "\n".join(lines)


def unknown_key(rng, text):
    lines = _lines(text)
    lines.insert(rng.randrange(len(lines) + 1), rng.choice(
        ["speed = 3", "P99 = 1000.0", "inertia = 12", "sample = 12", "default = 900.0",
         'card = "ball"', "[pump.9]", "[extra]", "[valves.NOPE]", "[devices.J1]",
         "[[scenarios]]", "wave_speed = 1200.0"]))
    return "\n".join(lines)


def typo_table(rng, text):
    heads = [m.span() for m in re.finditer(r"(?m)^\[+[\w.\-]+\]+", text)]
    if not heads:
        return text
    a, b = rng.choice(heads)
    head = text[a:b]
    inner = head.strip("[]")
    changed = rng.choice([inner[:-1], inner + "s", inner.replace(".", "_"), inner.upper(),
                          inner.split(".")[0] + ".NOPE"])
    brackets = "[[" if head.startswith("[[") else "["
    return text[:a] + brackets + changed + brackets.replace("[", "]") + text[b:]


TOML_MUTATIONS = (typo_key, bad_value, bad_value, delete_line, duplicate_line, unknown_key,
                  typo_table, truncate)


# ---------------------------------------------------------------- one case, in a worker
NON_FINITE = re.compile(r"(?i)(?<![\w.])[-+]?(nan|inf)(?![\w])")


def run_case(case: dict, folder: Path) -> tuple[str, str]:
    """('error' | 'ok' | 'fail', detail) of one case, its files written into ``folder``."""
    import warnings

    import hydronet

    for name, data in case["files"].items():
        (folder / name).write_bytes(data)
    entry = folder / case["entry"]
    before = set(os.listdir("."))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if case["kind"] == "inp":
                outcome = _run_network(case, entry, folder)
            elif case["kind"] == "card":
                outcome = _run_card(entry, folder)
            else:
                from hydronet.optimise.study import load_study

                load_study(entry)
                outcome = ("ok", "study loaded")
    except hydronet.HydronetError as exc:
        message = str(exc)
        outcome = ("error", message) if "\n" not in message else \
            ("fail", f"multi-line error: {message!r}")
    except Exception:  # noqa: BLE001 - any other exception is what the fuzz looks for
        outcome = ("fail", traceback.format_exc(limit=-6))
    stray = set(os.listdir(".")) - before
    if stray:
        for name in stray:
            with contextlib.suppress(OSError):
                os.remove(name)
        outcome = ("fail", f"left files in the current folder: {sorted(stray)}; "
                           f"{outcome[0]}: {outcome[1]}")
    return outcome


def _run_network(case: dict, entry: Path, folder: Path) -> tuple[str, str]:
    import numpy as np
    import pandas as pd

    import hydronet
    from hydronet.cli import main

    net = hydronet.load(entry)
    for table, columns in ((net.pipes, ["length", "diameter", "roughness", "wave_speed"]),
                           (net.nodes, ["elevation", "base_demand"])):
        values = table[columns].to_numpy(dtype=float)
        if not np.isfinite(values).all():
            return "fail", f"load returned non-finite {columns} values"
    code, out, err = _cli(main, ["info", str(entry)])
    problem = _cli_problem(code, out, err)
    if problem:
        return "fail", f"info: {problem}"
    state = hydronet.steady(net)
    if not np.isfinite(state.head.to_numpy(dtype=float)).all():
        return "fail", "steady returned a non-finite head"
    rng = random.Random(case["id"])
    duration = rng.choice((0.05, 0.1, 0.2))
    dt = duration / rng.choice((10, 20, 40))
    event = _event(net)
    sim = hydronet.Transient(net, dt=dt, duration=duration, allow_coarse=True)
    if event[0] == "close":
        sim.close_valve(event[1], 0.2 * duration, 0.5 * duration)
    elif event[0] == "trip":
        sim.trip_pump(event[1], 0.2 * duration)
    else:
        sim.burst(event[1], 0.2 * duration, 0.2 * duration, 0.01)
    res = sim.run()
    for name in ("head", "flow"):
        frame = getattr(res, name)
        if not np.isfinite(frame.to_numpy(dtype=float)).all():
            return "fail", f"surge returned non-finite {name}"
    if case.get("cli_surge"):
        out_dir = folder / "out"
        code, out, err = _cli(main, ["surge", str(entry), f"--{event[0]}", event[1],
                                     "--tend", str(duration), "--dt", str(dt), "--start",
                                     str(0.2 * duration), "--duration", str(0.5 * duration),
                                     "--at", str(0.2 * duration), "--burst-start",
                                     str(0.2 * duration), "--csv", "--no-progress", "--out",
                                     str(out_dir)])
        problem = _cli_problem(code, out, err)
        if problem:
            return "fail", f"surge CLI: {problem}"
        if code == 0:
            for csv in out_dir.glob("*.csv"):
                frame = pd.read_csv(csv, index_col=0)
                numbers = frame.select_dtypes("number").to_numpy(dtype=float)
                if numbers.size and not np.isfinite(numbers).all():
                    return "fail", f"surge CLI wrote non-finite values in {csv.name}"
    return "ok", f"ran {event[0]} {event[1]}"


def _event(net) -> tuple[str, str]:
    if len(net.valves):
        return "close", str(net.valves.index[0])
    if len(net.pumps):
        return "trip", str(net.pumps.index[0])
    junctions = net.nodes.index[net.nodes["type"] == "junction"]
    return "burst", str(junctions[0]) if len(junctions) else str(net.nodes.index[0])


def _run_card(entry: Path, folder: Path) -> tuple[str, str]:
    from hydronet.network.catalogue import catalogue, load_card

    cards = catalogue(folder)  # never raises: a broken card is set aside
    if not cards or "gate-wedge" not in cards:
        return "fail", "a broken card hid the bundled ones"
    card = load_card(entry)
    if card.model in ("gate", "ball", "butterfly", "globe"):
        curve = card.curve()
        if not all(math.isfinite(curve.loss_coefficient(s)) for s in (0.25, 0.5, 1.0)):
            return "fail", f"card {card.id}: a non-finite loss coefficient"
    return "ok", f"card {card.id} loaded"


def _cli(main, argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _cli_problem(code: int, out: str, err: str) -> str | None:
    """What is wrong with a CLI run's exit status and output, or None."""
    if code == 1:
        if err.count("\n") != 1 or not err.startswith("hydronet: error:"):
            return f"exit 1 without a one-line error: {err!r}"[:500]
        return None
    if code != 0:
        return f"exit status {code}: {err!r}"[:500]
    if "Traceback" in out + err:
        return "a traceback was printed"
    if NON_FINITE.search(out):
        return f"printed a non-finite number: {out!r}"[:500]
    return None


def worker(conn) -> None:
    """Run the cases sent on ``conn`` until it sends None; answer (id, outcome)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    home = Path(tempfile.mkdtemp(prefix="hydronet-fuzz-"))
    os.chdir(home)  # stray files would land here (and are looked for)
    import warnings

    import hydronet

    with warnings.catch_warnings():  # load numba's kernels before the first timed case
        warnings.simplefilter("ignore")
        (home / "warm.inp").write_text(TINY)
        net = hydronet.load(home / "warm.inp")
        sim = hydronet.Transient(net, dt=0.005, duration=0.05)
        sim.trip_pump("PU1", 0.01)
        sim.run()
        (home / "warm.inp").unlink()
    conn.send("ready")
    while True:
        case = conn.recv()
        if case is None:
            break
        folder = Path(tempfile.mkdtemp(prefix="case-", dir=home))
        try:
            outcome = run_case(case, folder)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        conn.send((case["id"], outcome))
    shutil.rmtree(home, ignore_errors=True)


# ---------------------------------------------------------------- the pool
class _Worker:
    def __init__(self, ctx):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=worker, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.case = None
        self.since = time.monotonic()
        self.ready = False

    def kill(self) -> None:
        self.process.kill()
        self.process.join(5)
        self.conn.close()


def run_pool(cases: list[dict], workers: int = WORKERS) -> dict[int, tuple[str, str]]:
    """Every case's (status, detail); a case over CASE_TIMEOUT is ('hang', ...)."""
    ctx = multiprocessing.get_context("spawn")
    todo = list(reversed(cases))
    results: dict[int, tuple[str, str]] = {}
    pool = [_Worker(ctx) for _ in range(min(workers, len(cases)))]
    try:
        while len(results) < len(cases):
            for w in pool:
                if w.ready and w.case is None and todo:
                    w.case = todo.pop()
                    w.since = time.monotonic()
                    w.conn.send(w.case)
            ready = wait([w.conn for w in pool], timeout=1.0)
            now = time.monotonic()
            for i, w in enumerate(pool):
                if w.conn in ready:
                    try:
                        message = w.conn.recv()
                    except EOFError:  # the worker died (a crash in compiled code)
                        if w.case is None:
                            raise RuntimeError("a fuzz worker died starting") from None
                        results[w.case["id"]] = ("fail", "the worker process died")
                        w.kill()
                        pool[i] = _Worker(ctx)
                        continue
                    if message == "ready":
                        w.ready = True
                    else:
                        results[message[0]] = message[1]
                        w.case = None
                    continue
                limit = CASE_TIMEOUT if w.ready else START_TIMEOUT
                if now - w.since > limit:
                    if w.case is None:
                        raise RuntimeError("a fuzz worker did not start")
                    results[w.case["id"]] = ("hang", f"no answer in {CASE_TIMEOUT:.0f} s")
                    w.kill()
                    pool[i] = _Worker(ctx)
    finally:
        for w in pool:
            if w.process.is_alive():
                with contextlib.suppress(OSError, BrokenPipeError):
                    w.conn.send(None)
                w.process.join(10)
                if w.process.is_alive():
                    w.kill()
    return results


def _dump(cases: list[dict], results: dict, bad: list[int]) -> None:
    folder = os.environ.get("HYDRONET_FUZZ_DUMP")
    if not folder:
        return
    for cid in bad:
        target = Path(folder) / f"case-{cid:03d}"
        target.mkdir(parents=True, exist_ok=True)
        for name, data in cases[cid]["files"].items():
            (target / name).write_bytes(data)
        (target / "outcome.txt").write_text(f"{cases[cid]['what']}\n{results[cid]}\n")


# ---------------------------------------------------------------- the tests
def test_generator_is_seeded_and_varied():
    a, b = make_cases(), make_cases()
    assert len(a) >= 300
    assert [c["files"] for c in a] == [c["files"] for c in b]
    assert make_cases(SEED + 1)[0]["files"] != a[0]["files"] or \
        make_cases(SEED + 1)[1]["files"] != a[1]["files"]
    assert {c["kind"] for c in a} == {"inp", "card", "study"}
    what = " ".join(c["what"] for c in a)
    for op in (*INP_MUTATIONS, *TOML_MUTATIONS):
        assert op.__name__ in what
    assert any(b"\r\n" in data for c in a for data in c["files"].values())


def test_the_checker_catches_what_it_should(tmp_path):
    """The fuzz's own judge: a non-finite printed number, a multi-line CLI error and an
    unexpected exception are failures; a clean InputError is not."""
    assert _cli_problem(0, "pressure nan–inf m\n", "") is not None
    assert _cli_problem(1, "", "hydronet: error: a\nb\n") is not None
    assert _cli_problem(1, "", "hydronet: error: bad input\n") is None
    assert _cli_problem(0, "inflow 12 m, info 3\n", "") is None
    card = dict(id=0, kind="card", files={"x.toml": b"id = 3\n"}, entry="x.toml")
    assert run_case(card, tmp_path)[0] == "error"


def test_fuzz_inputs_end_cleanly():
    cases = make_cases()
    start = time.monotonic()
    results = run_pool(cases)
    elapsed = time.monotonic() - start
    bad = sorted(cid for cid, (status, _) in results.items() if status in ("fail", "hang"))
    counts = {s: sum(1 for r in results.values() if r[0] == s)
              for s in ("ok", "error", "fail", "hang")}
    print(f"fuzz: {len(cases)} cases in {elapsed:.1f} s on {WORKERS} workers: {counts}",
          file=sys.stderr)
    _dump(cases, results, bad)
    report = "\n".join(f"case {cid} ({cases[cid]['what']}): {results[cid][0]}: "
                       f"{results[cid][1][-800:]}" for cid in bad[:10])
    assert not bad, f"{len(bad)} of {len(cases)} fuzz cases failed:\n{report}"
    assert counts["ok"] >= 20 and counts["error"] >= 100  # both paths were exercised
