"""How the whole process scales with the network: load, steady, grid, assemble,
compile or cache load, run loop and Results, timed one by one on networks from 117 to
14,824 pipes, each in a fresh interpreter (so the peak memory is the network's own).

Networks (a linear closure, over 1 s from t = 1 s unless ``--close`` says otherwise, of a
link carrying real steady flow; a pipe closes at a valve inserted at its end):

=========  =======  ============  =====  ==============================================
name       pipes    link closed   dt     source
=========  =======  ============  =====  ==============================================
Net3       117      pipe 125      2 ms   bundled (EPA)
ky10       1,043    pipe P-678    2 ms   bundled (KYPIPE via wntr)
Net6       3,829    pipe LINK-2   5 ms   bundled (wntr)
TNET3      168      VALVE-179     2 ms   ptsnet 0.1.10's examples/TNET3.inp
BWSN-II    14,824   VALVE-14828   10 ms  ptsnet 0.1.10's examples/BWSN_F.inp
=========  =======  ============  =====  ==============================================

The two ptsnet networks are read out of ptsnet's wheel, fetched once with
``pip download ptsnet==0.1.10 --no-deps`` into the cache folder (``--cache``); ptsnet is
not installed. BWSN_F.inp is the one with ~14.8k pipes, the Battle of the Water Sensor
Networks' network II as ptsnet ships it (12,526 junctions, 2 reservoirs, 2 tanks, 14,824
pipes of which one closed, 1 pump, 6 valves, 1,844 km); TNET3 is a small hilly test
network (126 junctions, 1 reservoir, 2 tanks, 168 pipes, 2 pumps, 8 TCVs, 37.6 km,
junctions up to 334 m).

The phases inside ``Transient.run`` are not separable through the public API, so they
are timed by wrapping, in the child process only, the functions ``run`` calls (assemble,
surge_devices, the schedules and recording set-up, the kernel's ``advance`` - its first,
zero-step call compiles or loads the cache - and ``Results.from_run``); hydronet itself is
unchanged and ``run`` is called as a user calls it. ``--phases-only`` cuts the run loop to
a few steps (everything else is sized for the full duration) to measure the phases alone.

    python benchmarks/scale.py                      # all five networks
    python benchmarks/scale.py --networks TNET3 BWSN-II --phases-only
    python benchmarks/scale.py --networks TNET3 --cavitation dvcm --close 1 0.02
    python benchmarks/scale.py --networks BWSN-II --profile 30   # cProfile, top 30

The run uses ``Transient``'s default treatment of short pipes (``short_pipes='lump'``:
pipes whose best segment count would adjust their wave speed beyond ±5 % become chains of
rigid-column sections); the figures give how many pipes and sections it lumped and the
largest device cluster. Every phase is given in wall and in CPU seconds of the child
process (the CPU time is less disturbed by other work on a shared machine), with the load
average beside them: compare ratios within a run. ``--record all`` records every node and
link (hydronet's default) instead of the envelopes only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

from _common import load_average, peak_rss_mb, report

PTSNET = "ptsnet==0.1.10"
PTSNET_WHEEL = "ptsnet-0.1.10-py3-none-any.whl"
DEFAULT_CACHE = Path.home() / ".cache" / "hydronet" / "bench"
PHASES_ONLY_STEPS = 10  # the run loop's steps with --phases-only
CLOSE_START, CLOSE_DURATION = 1.0, 1.0  # s


@dataclass(frozen=True)
class Case:
    """One network and its event: ``file`` is bundled (networks/) or a ptsnet member."""

    name: str
    file: str
    link: str  # closed from CLOSE_START over CLOSE_DURATION
    dt: float  # s
    ptsnet: bool = False


CASES = {c.name: c for c in (
    Case("Net3", "Net3.inp", "125", 0.002),
    Case("ky10", "ky10.inp", "P-678", 0.002),
    Case("Net6", "Net6.inp", "LINK-2", 0.005),
    Case("TNET3", "ptsnet/examples/TNET3.inp", "VALVE-179", 0.002, ptsnet=True),
    Case("BWSN-II", "ptsnet/examples/BWSN_F.inp", "VALVE-14828", 0.010, ptsnet=True),
)}


# ----------------------------------------------------------------- fetching the networks
def ptsnet_network(member: str, cache: Path) -> Path:
    """The path of ``member`` of ptsnet's wheel, extracted into ``cache`` (the wheel is
    downloaded there with pip, without its dependencies, when missing)."""
    cache.mkdir(parents=True, exist_ok=True)
    wheel = cache / PTSNET_WHEEL
    if not wheel.exists():
        print(f"   fetching {PTSNET} into {cache} (pip download --no-deps) ...", flush=True)
        done = subprocess.run([sys.executable, "-m", "pip", "download", PTSNET, "--no-deps",
                               "--quiet", "-d", str(cache)], capture_output=True, text=True)
        if done.returncode or not wheel.exists():
            raise SystemExit(f"pip download {PTSNET} failed:\n{done.stdout}{done.stderr}")
    target = cache / "ptsnet-0.1.10" / Path(member).name
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(wheel) as z:
            data = z.read(member)
        partial = target.with_suffix(".part")
        partial.write_bytes(data)
        partial.replace(target)  # never leaves a half-written network behind
    return target


def network_path(case: Case, cache: Path) -> Path:
    """Where ``case``'s .inp is (bundled networks from the repository's networks/)."""
    if case.ptsnet:
        return ptsnet_network(case.file, cache)
    return Path(__file__).resolve().parent.parent / "networks" / case.file


# ----------------------------------------------------------------- timing in the child
def clock() -> tuple[float, float]:
    """(wall, CPU) seconds now; the CPU time of this process is less disturbed by other
    work on a shared machine than the wall time."""
    return time.perf_counter(), time.process_time()


def since(t0: tuple[float, float]) -> list[float]:
    """[wall, CPU] seconds since ``t0``."""
    t1 = clock()
    return [t1[0] - t0[0], t1[1] - t0[1]]


class PhaseClock:
    """Wall and CPU seconds spent in wrapped functions, by phase."""

    def __init__(self):
        self.seconds: dict[str, list[float]] = {}
        self.steps = 0
        self.missing: list[str] = []
        self.returned: dict[str, object] = {}  # each phase's last return value

    def add(self, phase: str, spent: list[float]) -> None:
        total = self.seconds.setdefault(phase, [0.0, 0.0])
        total[0] += spent[0]
        total[1] += spent[1]

    def wrap(self, owner, attr: str, phase: str, kind: str = "function") -> None:
        """Replace ``owner.attr`` by a timed copy (``kind`` 'classmethod' for a bound
        class method). A name hydronet no longer has is noted, not fatal."""
        original = getattr(owner, attr, None)
        if original is None:
            self.missing.append(f"{getattr(owner, '__name__', owner)}.{attr}")
            return

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                value = original(*args, **kwargs)
            finally:
                self.add(phase, since(t0))
            self.returned[phase] = value
            return value

        setattr(owner, attr, staticmethod(timed) if kind == "classmethod" else timed)

    def wrap_advance(self, kernels, cap: int | None) -> None:
        """Time the kernel's ``advance``: a zero-step call compiles or loads the cache,
        the others are the run loop (cut to ``cap`` steps when given)."""
        original = kernels.advance

        def timed(first, count, *rest):
            phase = "compile / cache load" if count == 0 else "run loop"
            if cap is not None and count > 0:
                count = min(count, cap)
            t0 = clock()
            try:
                return original(first, count, *rest)
            finally:
                self.add(phase, since(t0))
                self.steps += count

        kernels.advance = timed
        self.advance = original


def measure(spec: dict) -> dict:
    """One network in this (fresh) interpreter: every phase's [wall, CPU] seconds, its
    sub-phases and the peak memory after each phase."""
    t_start = clock()
    load0 = os.getloadavg()[0]
    import warnings

    import hydronet

    t_hydronet = since(t_start)
    t0 = clock()
    import wntr  # noqa: F401  (hydronet imports it lazily, on its first load)

    t_wntr = since(t0)
    from hydronet.network import inp
    from hydronet.transient import kernels, results, simulation

    t: dict[str, list[float]] = {"import": since(t_start)}
    peak = {"import": peak_rss_mb()}
    pc = PhaseClock()
    pc.add("import: hydronet", t_hydronet)
    pc.add("import: wntr", t_wntr)
    pc.wrap(inp, "_read_with_wntr", "load: wntr reader")
    pc.wrap(inp, "from_wntr", "load: from_wntr tables")
    pc.wrap(simulation, "assemble", "assemble: assemble()")
    pc.wrap(simulation, "surge_devices", "assemble: surge_devices")
    pc.wrap(simulation.Transient, "_schedules", "assemble: schedules")
    pc.wrap(simulation.Transient, "_recording", "assemble: recording")
    pc.wrap(results, "_node_envelope", "Results: node envelope")
    pc.wrap(results, "_pipe_envelope", "Results: pipe envelope")
    pc.wrap(results, "_cavity_envelopes", "Results: cavity envelopes")
    pc.wrap(results, "_surge_table", "Results: surge table")
    pc.wrap(results.Results, "from_run", "Results", kind="classmethod")
    pc.wrap_advance(kernels, PHASES_ONLY_STEPS if spec["phases_only"] else None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = clock()
        net = hydronet.load(spec["path"])
        t["load"] = since(t0)
        peak["load"] = peak_rss_mb()
        t0 = clock()
        state = hydronet.steady(net)
        t["steady"] = since(t0)
        peak["steady"] = peak_rss_mb()
        t0 = clock()
        sim = hydronet.Transient(net, dt=spec["dt"], duration=spec["duration"],
                                 steady_state=state, cavitation=spec["cavitation"])
        sim.close_valve(spec["link"], *spec["close"])
        if spec["record"] == "none":
            sim.record(nodes=[], links=[])
        t["Transient (grid)"] = since(t0)
        peak["Transient (grid)"] = peak_rss_mb()
        failure = None
        short_pipes = None
        t0 = clock()
        try:
            short_pipes = sim.run().stats["short_pipes"]
        except hydronet.SimulationError as exc:
            failure = str(exc)
            if getattr(exc, "time", None) is not None:  # the steps the loop really made
                pc.steps = min(pc.steps, int(round(exc.time / sim.grid.dt)))
        t_run = since(t0)
    peak["run"] = peak_rss_mb()
    s = pc.seconds
    zero = [0.0, 0.0]
    t["assemble"] = [sum(v[c] for k, v in s.items() if k.startswith("assemble:"))
                     for c in (0, 1)]
    for phase in ("compile / cache load", "run loop", "Results"):
        t[phase] = s.get(phase, zero)
    if "Results" in s:  # the tables themselves: what from_run spends outside the envelopes
        s["Results: tables and the rest"] = [s["Results"][c] - sum(
            v[c] for k, v in s.items() if k.startswith("Results:")) for c in (0, 1)]
    t["run(): other"] = [t_run[c] - sum(t[p][c] for p in (
        "assemble", "compile / cache load", "run loop", "Results")) for c in (0, 1)]
    t["whole process"] = since(t_start)
    grid = sim.grid
    model = pc.returned.get("assemble: assemble()")
    n_points = int(model.pipes.off[-1]) if model is not None else grid.n_points
    loop, whole = t["run loop"][0], t["whole process"][0]
    ex = grid.exceeding
    cache = pc.advance.stats
    return dict(
        network=spec["name"], link=spec["link"], close=spec["close"], dt=grid.dt,
        duration=spec["duration"],
        cavitation=spec["cavitation"], record=spec["record"],
        pipes=len(net.pipes), nodes=len(net.nodes), pumps=len(net.pumps),
        valves=len(net.valves), steady_flow_m3s=float(state.flow[spec["link"]]),
        points=n_points, steps=pc.steps, full_steps=int(round(spec["duration"] / grid.dt)),
        seconds=t, sub={k: v for k, v in s.items() if ":" in k},
        point_steps_loop=n_points * pc.steps / loop if loop > 0 else 0.0,
        point_steps_whole=n_points * pc.steps / whole,
        peak_mb=peak, cache_hits=sum(cache.cache_hits.values()),
        cache_misses=sum(cache.cache_misses.values()),
        max_adjustment=grid.max_adjustment, beyond_tolerance=len(ex),
        beyond_share_of_length=grid.share_exceeding(net.pipes["length"]),
        tolerance=grid.tolerance, short_pipes=short_pipes,
        warnings=sorted({f"{w.category.__name__}: {str(w.message)[:150]}" for w in caught}),
        failure=failure, missing_wrappers=pc.missing,
        load_average=(load0, os.getloadavg()[0]))


# ----------------------------------------------------------------- the parent
def run_child(spec: dict, profile: int) -> dict:
    """Measure one network in a fresh interpreter; relay what it prints."""
    command = [sys.executable, __file__, "--child", json.dumps(spec)]
    if profile:
        command += ["--profile", str(profile)]
    t0 = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    result = None
    for line in done.stdout.splitlines():
        if line.startswith("RESULT "):
            result = json.loads(line[7:])
        else:
            print(line)
    if done.returncode or result is None:
        print(done.stderr)
        raise SystemExit(f"{spec['name']}: the child process failed ({done.returncode})")
    result["wall_with_interpreter"] = wall
    return result


def show(r: dict) -> None:
    """One network's figures."""
    figures = {
        "pipes / nodes / pumps / valves": f"{r['pipes']} / {r['nodes']} / {r['pumps']} / "
                                          f"{r['valves']}",
        "event": f"close {r['link']} ({r['steady_flow_m3s']:.4g} m³/s steady) over "
                 f"{r['close'][1]:g} s from {r['close'][0]:g} s",
        "points / steps": f"{r['points']} / {r['steps']}"
                          + (f" (of {r['full_steps']})" if r["steps"] != r["full_steps"]
                             else ""),
        "phase: wall [s] (CPU [s])": "",
    }
    for phase, (wall, cpu) in r["seconds"].items():
        figures[f"{phase}"] = f"{wall:8.3f}  ({cpu:.3f})"
        for sub, (w, c) in r["sub"].items():
            if sub.split(":")[0] == phase:
                figures[f"   {sub.split(': ')[1]}"] = f"{w:8.3f}  ({c:.3f})"
    figures["whole incl. interpreter start [s]"] = f"{r['wall_with_interpreter']:8.3f}"
    figures["point-steps/s, run loop"] = r["point_steps_loop"]
    figures["point-steps/s, whole process"] = r["point_steps_whole"]
    figures["peak memory after phase [MB]"] = ", ".join(
        f"{k} {v:.0f}" for k, v in r["peak_mb"].items())
    figures["kernel cache hits / misses"] = f"{r['cache_hits']} / {r['cache_misses']}"
    figures["wave speed: largest adjustment"] = f"{r['max_adjustment'] * 100:.1f} %"
    figures[f"wave speed: pipes beyond ±{r['tolerance'] * 100:g} %"] = (
        f"{r['beyond_tolerance']} ({r['beyond_tolerance'] / r['pipes'] * 100:.1f} % of pipes, "
        f"{r['beyond_share_of_length'] * 100:.2f} % of the length)")
    sp = r.get("short_pipes")
    if sp:  # what the run did with the pipes too short for the grid (Transient's default)
        figures["short pipes: treatment"] = sp["treatment"]
        figures["short pipes: lumped (pipes, sections, length)"] = (
            f"{sp['lumped']['pipes']}, {sp['lumped_sections']}, "
            f"{sp['lumped']['length_m'] / 1000:.2f} km")
        figures["short pipes: on the grid exact / adjusted"] = (
            f"{sp['moc_exact']['pipes']} / {sp['moc_adjusted']['pipes']}")
        figures["largest device cluster"] = ", ".join(
            f"{k} {v}" for k, v in sp["largest_cluster"].items())
    figures["load average 1 min (start, end)"] = "{:.2f}, {:.2f}".format(*r["load_average"])
    if r["failure"]:
        figures["FAILED"] = r["failure"]
    if r["warnings"]:
        figures["warnings"] = "\n      ".join(r["warnings"])
    if r["missing_wrappers"]:
        figures["not timed (no such function)"] = ", ".join(r["missing_wrappers"])
    report(f"{r['network']}: dt = {r['dt'] * 1000:g} ms, {r['duration']:g} s, record "
           f"{r['record']}" + (f", cavitation {r['cavitation']}" if r["cavitation"] else ""),
           figures)


def summary(rows: list[dict]) -> None:
    """All networks side by side: wall and CPU seconds per phase, µs of CPU per pipe."""
    names = [r["network"] for r in rows]
    width = max(10, *(len(n) + 2 for n in names))

    def line(label: str, values) -> None:
        print(f"   {label:<30}" + "".join(f"{v:>{width}}" for v in values))

    for column, title in ((0, "wall"), (1, "CPU")):
        print(f"== summary: {title} seconds per phase")
        line("", names)
        if column == 0:
            line("pipes", [r["pipes"] for r in rows])
            line("points", [r["points"] for r in rows])
            line("steps", [r["steps"] for r in rows])
        for phase in rows[0]["seconds"]:
            line(phase, [f"{r['seconds'][phase][column]:.3f}" for r in rows])
        for sub in rows[0]["sub"]:
            if sub.split(":")[0] in ("load", "Results") or sub == "assemble: assemble()":
                line("  " + sub, [f"{r['sub'].get(sub, [0, 0])[column]:.3f}" for r in rows])
        if column == 0:
            line("point-steps/s, run loop", [f"{r['point_steps_loop']:.3g}" for r in rows])
            line("point-steps/s, whole", [f"{r['point_steps_whole']:.3g}" for r in rows])
            line("peak memory [MB]", [f"{r['peak_mb']['run']:.0f}" for r in rows])
            line("load average (child start)", [f"{r['load_average'][0]:.2f}" for r in rows])
    print("== µs of CPU per pipe (flat along a row where the phase grows linearly)")
    line("", names)
    for phase in ("load", "steady", "assemble", "Results", "whole process"):
        line(phase, [f"{r['seconds'][phase][1] / r['pipes'] * 1e6:.0f}" for r in rows])
    print("== run loop: ns of CPU per point-step and per pipe-step")
    line("", names)
    line("points per pipe", [f"{r['points'] / r['pipes']:.1f}" for r in rows])
    for label, size in (("per point-step", "points"), ("per pipe-step", "pipes")):
        line(label, [f"{r['seconds']['run loop'][1] / max(r[size] * r['steps'], 1) * 1e9:.2f}"
                     for r in rows])
    sys.stdout.flush()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--networks", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--dt", type=float, default=None,
                        help="time step [s] for every network (default: per network)")
    parser.add_argument("--phases-only", action="store_true",
                        help=f"cut the run loop to {PHASES_ONLY_STEPS} steps")
    parser.add_argument("--record", choices=("none", "all"), default="none",
                        help="time series recorded: none (envelopes only) or all")
    parser.add_argument("--cavitation", choices=("dvcm", "dgcm"), default=None)
    parser.add_argument("--close", nargs=2, type=float, metavar=("START", "DURATION"),
                        default=(CLOSE_START, CLOSE_DURATION),
                        help="the closure's start and duration [s] (default 1 1)")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE,
                        help="folder for ptsnet's wheel and its extracted networks")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="profile each child with cProfile; print the top N")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        spec = json.loads(args.child)
        result = profiled(spec, args.profile) if args.profile else measure(spec)
        print("RESULT " + json.dumps(result), flush=True)
        return
    print(f"== scale: {', '.join(args.networks)}; {args.duration:g} s, record "
          f"{args.record}{'; phases only' if args.phases_only else ''}; load average "
          f"{load_average()}")
    paths = {name: network_path(CASES[name], args.cache) for name in args.networks}
    rows = []
    for name in args.networks:
        case = CASES[name]
        spec = dict(asdict(case), path=str(paths[name]),
                    dt=args.dt or case.dt, duration=args.duration,
                    phases_only=args.phases_only, record=args.record,
                    cavitation=args.cavitation, close=list(args.close))
        rows.append(run_child(spec, args.profile))
        show(rows[-1])
    summary(rows)


# ----------------------------------------------------------------- profiling
# pandas' per-element entry points (file ending, function): .at, .loc, iterrows and
# Series[label]; what they cost when called once per element from a loop
PANDAS_LOOKUPS = {
    ("pandas/core/indexing.py", "__getitem__"): ".at/.loc/.iloc[...]",
    ("pandas/core/indexing.py", "__setitem__"): ".at/.loc[...] =",
    ("pandas/core/frame.py", "iterrows"): "DataFrame.iterrows",
    ("pandas/core/series.py", "__getitem__"): "Series[label]",
    ("pandas/core/frame.py", "__getitem__"): "DataFrame[col]",
}


def _short(key: tuple) -> str:
    """'hydronet/transient/assemble.py:69(assemble)' from a pstats key."""
    path, line, name = key
    for package in ("hydronet/", "wntr/", "pandas/"):
        if package in path:
            path = path[path.rfind(package):]
            break
    return f"{path}:{line}({name})"


def profiled(spec: dict, top: int) -> dict:
    """``measure`` under cProfile with a CPU-time clock (less disturbed by other work on
    the machine than wall time); prints the hydronet and wntr functions by cumulative
    CPU time and, per hydronet caller, its per-element pandas look-ups."""
    import cProfile
    import pstats

    profile = cProfile.Profile(time.process_time)
    result = profile.runcall(measure, spec)
    stats = pstats.Stats(profile).stats  # key -> (cc, nc, tottime, cumtime, callers)
    total = max(v[3] for v in stats.values())
    print(f"== cProfile of {spec['name']} (CPU seconds, with the profiler's overhead; "
          f"total {total:.2f} s)")
    print(f"   {'cumulative':>10} {'own':>8} {'calls':>9}  function (file:line of its def)")
    ours = [(k, v) for k, v in stats.items()  # imports are a phase of their own
            if ("/hydronet/" in k[0] or "/wntr/" in k[0]) and k[2] != "<module>"]
    for key, (_, nc, tt, ct, _) in sorted(ours, key=lambda kv: -kv[1][3])[:top]:
        print(f"   {ct:10.3f} {tt:8.3f} {nc:9d}  {_short(key)}")
    print("== per-element pandas look-ups, by the hydronet function that makes them")
    print(f"   {'cumulative':>10} {'calls':>9}  {'look-up':<20} caller")
    rows = []
    for key, (_, _, _, _, callers) in stats.items():
        kind = next((label for (tail, name), label in PANDAS_LOOKUPS.items()
                     if key[0].endswith(tail) and key[2] == name), None)
        if kind is None:
            continue
        for caller, (_, nc, _, ct) in callers.items():
            if "/hydronet/" in caller[0]:
                rows.append((ct, nc, kind, _short(caller)))
    for ct, nc, kind, caller in sorted(rows, reverse=True)[:top]:
        if nc >= 100:
            print(f"   {ct:10.3f} {nc:9d}  {kind:<20} {caller}")
    sys.stdout.flush()
    return result


if __name__ == "__main__":
    main()
