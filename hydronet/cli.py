"""The ``hydronet`` command: info, surge, report, compare, demo, spectrum, stability,
optimise.

Errors print one line and exit with status 1 (``--traceback`` shows the Python traceback);
``surge --limits`` exits with status 4 when the run violates an acceptance limit (the
verdict and the five worst rows printed, ``acceptance.csv`` written beside the results);
an interruption (Ctrl-C: status 130, SIGTERM: status 143) first removes what was being
written. Warnings print one line each (``hydronet: warning: ...``). Result folders are
written whole or not at all (:mod:`hydronet.output_folders`).
"""

from __future__ import annotations

import argparse
import importlib.resources
import json
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import hydronet
from hydronet import __version__
from hydronet.elements.cavity import vapour_gauge_head
from hydronet.errors import AssumptionWarning, HydronetError, HydronetWarning
from hydronet.errors import InputError as HydronetInputError
from hydronet.frequency.admittance import NetworkAdmittance
from hydronet.frequency.stability import NYQUIST_SHARE, grid_nyquist, remedies
from hydronet.network.at_time import clock, parse_time
from hydronet.network.sidecar import check_limit_ids, read_limits_file
from hydronet.transient.event_kinds import EVENTS, apply_event, parse_cli_event, parse_event
from hydronet.transient.grid import make_grid
from hydronet.transient.summary import extremes_line

DEMO_NETWORK = "Net3.inp"
DEMO_PUMP = "335"
DEMO_DURATION = 30.0  # s simulated by `hydronet demo`
DEMO_DT = 0.002  # s
EXIT_ERROR, EXIT_INTERRUPTED, EXIT_TERMINATED = 1, 130, 143
EXIT_LIMIT_VIOLATED = 4  # surge --limits: the run violates an acceptance limit
WORST_ROWS = 5  # acceptance rows printed by surge --limits
# wntr's note when an .inp's headloss formula differs from its default: not the user's concern
IGNORED_WARNINGS = ("Changing the headloss formula",)


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every cleanup runs (not an Exception, so
    no ``except Exception`` swallows it)."""


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hydronet`` command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    with _sigterm_raises(), _one_line_warnings():
        try:
            return args.func(args)
        except HydronetError as exc:
            if args.traceback:
                raise
            _error(str(exc))
            return EXIT_ERROR
        except KeyboardInterrupt:
            print("hydronet: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        except Terminated:
            print("hydronet: terminated", file=sys.stderr)
            return EXIT_TERMINATED
        except BrokenPipeError:  # the reader of our output went away (`| head`): quietly
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - Python flushes it at exit
            return EXIT_ERROR
        except OSError as exc:  # a file fault outside the writers that name their path
            if args.traceback:
                raise
            where = f"{exc.filename}: " if exc.filename else ""
            _error(f"{where}{exc.strerror or exc}")
            return EXIT_ERROR
        except Exception as exc:  # a bug: still one line, the details on request
            if args.traceback:
                raise
            _error(f"internal error {type(exc).__name__}: {exc} (rerun with --traceback "
                   f"for the details, and please report it)")
            return EXIT_ERROR


def _error(message: str) -> None:
    print(f"hydronet: error: {_one_line(message)}", file=sys.stderr)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


@contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While the command runs, SIGTERM raises :class:`Terminated` (a second one, during
    the cleanup, is ignored). Only in the main thread, where handlers can be set."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line on stderr, without Python's file and line."""
    label = "" if issubclass(category, HydronetWarning) else f" ({category.__name__})"
    print(f"hydronet: warning{label}: {_one_line(message)}", file=sys.stderr)


@contextmanager
def _one_line_warnings() -> Iterator[None]:
    with warnings.catch_warnings():
        warnings.simplefilter("default", HydronetWarning)
        for text in IGNORED_WARNINGS:
            warnings.filterwarnings("ignore", message=text)
        warnings.showwarning = _show_warning
        yield


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hydronet", description="Pressure transients in whole "
                                "EPANET water networks.")
    p.add_argument("--version", action="version", version=f"hydronet {__version__}")
    p.add_argument("--traceback", action="store_true", help="show tracebacks on errors")
    sub = p.add_subparsers(dest="command")

    info = sub.add_parser("info", help="describe a network, its steady state and grid")
    info.add_argument("network", help="EPANET .inp file")
    info.add_argument("--wave-speed", type=float, default=1200.0, help="m/s (default 1200)")
    info.add_argument("--dt", type=float, default=None, help="time step [s] (default: auto)")
    _start_option(info, "the steady state")
    info.set_defaults(func=_info)

    surge = sub.add_parser("surge", help="simulate a surge event and write results")
    surge.add_argument("network", help="EPANET .inp file")
    _run_options(surge)
    _start_option(surge, "the transient's initial state")
    ev = surge.add_argument_group("events")
    ev.add_argument("--close", metavar="LINK", action="append", default=[],
                    help="close a valve (or a pipe, at its end); repeatable")
    ev.add_argument("--open", metavar="LINK", action="append", default=[],
                    help="open a valve; repeatable")
    ev.add_argument("--start", type=float, default=1.0, help="valve movement start [s]")
    ev.add_argument("--duration", type=float, default=0.5, help="valve movement time [s]")
    ev.add_argument("--final", type=float, default=None, help="final relative opening")
    ev.add_argument("--law", default="linear", choices=["linear", "power"])
    ev.add_argument("--exponent", type=float, default=2.0, help="power-law exponent m")
    ev.add_argument("--trip", metavar="PUMP", action="append", default=[],
                    help="power failure of a pump; repeatable")
    ev.add_argument("--at", type=float, default=1.0, help="pump trip time [s]")
    ev.add_argument("--burst", metavar="NODE", action="append", default=[],
                    help="a burst at a junction; repeatable")
    ev.add_argument("--burst-start", type=float, default=1.0, help="[s]")
    ev.add_argument("--burst-duration", type=float, default=0.1, help="opening time [s]")
    ph = surge.add_argument_group("physics and protection")
    ph.add_argument("--friction", default="quasi-steady",
                    choices=["quasi-steady", "none", "brunone", "zielke", "vardy-brown"])
    ph.add_argument("--cavitation", default=None, choices=["dvcm", "dgcm"],
                    help="column separation model (default: none)")
    ph.add_argument("--temperature", type=float, default=20.0, help="water [°C]")
    ph.add_argument("--device", metavar="NODE=CARD[,KEY=VALUE...]", action="append",
                    default=[], help="a surge device from the catalogue at a junction, e.g. "
                                     "J1=air-vessel-2m3,gas_volume_m3=0.8 (repeatable)")
    ph.add_argument("--blockage", metavar="PIPE@DISTANCE:zeta=Z|area_ratio=M",
                    action="append", default=[],
                    help="a partial blockage inside a pipe, DISTANCE m from its start: loss "
                         "coefficient zeta on the pipe's velocity head or open area ratio, "
                         "e.g. P12@350:zeta=20 (repeatable)")
    ev.add_argument("--event", metavar="KIND:KEY=VALUE,...", action="append", default=[],
                    help="any event of the API by name, keys with units as in study files, "
                         "lists as a;b;c: e.g. trip_pump:pump=335,at_s=1 or "
                         "head_schedule:node=River,times_s=1;2,heads_m=220;230 "
                         "(repeatable; kinds: " + ", ".join(EVENTS) + ")")
    ev.add_argument("--no-controls", action="store_true",
                    help="ignore the .inp's [CONTROLS] and [RULES]; by default those that "
                         "can act within the run (on a node's pressure or head, a tank's "
                         "level, or the time) apply, and each firing is listed (a trigger "
                         "of the run itself: --event when:node=J1,below_m=25,"
                         "then=start_pump,target=PU1[,delay_s=..,duration_s=..,final=..])")
    ev.add_argument("--coeff", type=float, default=0.01,
                    help="burst orifice coefficient [m³/s per √m]")
    rec = surge.add_argument_group("recording (the envelopes always cover every node and "
                                   "pipe)")
    rec.add_argument("--record", metavar="NODES", default=None,
                     help="record the time series of only these nodes (comma-separated "
                          "ids); with --record alone no link is recorded")
    rec.add_argument("--record-links", metavar="LINKS", default=None,
                     help="record the flows of only these links (comma-separated ids); "
                          "with --record-links alone no node is recorded")
    rec.add_argument("--record-every", type=int, default=1, metavar="N",
                     help="record every N-th time step (default 1)")
    acc = surge.add_argument_group("acceptance")
    acc.add_argument("--limits", metavar="FILE", nargs="?", const="", default=None,
                     help="check the run against the acceptance limits of a TOML file's "
                          "[limits] table (the sidecar's schema; without FILE: the "
                          "sidecar's own); prints the verdict and the worst rows, writes "
                          "acceptance.csv, exits with status 4 on a violation")
    surge.add_argument("--short-pipes", choices=("lump", "adjust"), default="lump",
                       help="pipes too short for the grid (wave speed beyond the tolerance "
                            "at their best segment count): 'lump' them as rigid-column "
                            "sections (default: no wave speed changed) or 'adjust' their "
                            "wave speed to whole segments")
    surge.add_argument("--wave-speed-tolerance", type=float, default=0.05, metavar="FRACTION",
                       help="largest wave-speed adjustment |a'/a - 1| kept on the grid "
                            "(default 0.05)")
    surge.add_argument("--threads", type=int, default=None, metavar="N",
                       help="threads of the interior points' update (default 1; 2 pays "
                            "on networks of long pipes and few devices)")
    surge.add_argument("--allow-coarse", action="store_true",
                       help="accept a time step coarser than the network's shortest pipes "
                            "need (their wave speeds are adjusted more)")
    surge.add_argument("--report", action="store_true",
                       help="also write report.html (the HTML report) into the output folder")
    surge.set_defaults(func=_surge)

    rep = sub.add_parser("report", help="the HTML report of a run folder (one self-contained "
                         "file that opens offline)")
    rep.add_argument("run", help="a run folder written by `hydronet surge`")
    rep.add_argument("--out", required=True, help="the HTML file to write")
    rep.add_argument("--network", default=None, help="the run's .inp file (default: the one "
                     "its settings name)")
    rep.add_argument("--limits", default=None, metavar="FILE",
                     help="a limits TOML ([limits] as in the sidecar) for the acceptance table")
    rep.add_argument("--units", type=str.upper, choices=["SI", "US"], default=None,
                     help="units of the report (default: the .inp's flow units)")
    rep.set_defaults(func=_report)

    cmp_ = sub.add_parser("compare", help="two run folders side by side (envelopes, "
                          "verdicts, the nodes that changed most) as one HTML file")
    cmp_.add_argument("run_a", help="the first run folder (the reference)")
    cmp_.add_argument("run_b", help="the second run folder")
    cmp_.add_argument("--out", required=True, help="the HTML file to write")
    cmp_.add_argument("--network", default=None, help="the runs' .inp file (default: the one "
                      "the first run's settings name)")
    cmp_.add_argument("--limits", default=None, metavar="FILE",
                      help="a limits TOML for both runs' acceptance verdicts")
    cmp_.set_defaults(func=_compare)

    demo = sub.add_parser("demo", help=f"pump trip on the bundled {DEMO_NETWORK}")
    demo.add_argument("--out", default="hydronet-demo", help="output folder")
    demo.add_argument("--no-progress", action="store_true")
    _units_option(demo)
    demo.set_defaults(func=_demo)

    spec = sub.add_parser("spectrum", help="driving-point impedance at a node: Bode plot "
                          "with its resonances, and the spectrum as CSV")
    spec.add_argument("network", help="EPANET .inp file")
    spec.add_argument("--at", required=True, metavar="NODE", help="node id")
    spec.add_argument("--fmax", required=True, type=float, help="highest frequency [Hz]")
    spec.add_argument("--points", type=int, default=1000, help="frequencies in the sweep")
    spec.add_argument("--friction", default="steady",
                      choices=["steady", "none", "laminar", "unsteady"])
    spec.add_argument("--demand-model", default="fixed", choices=["fixed", "orifice"])
    spec.add_argument("--wave-speed", type=float, default=1200.0, help="m/s (default 1200)")
    spec.add_argument("--out", required=True, help="output folder")
    spec.set_defaults(func=_spectrum)

    stab = sub.add_parser("stability", help="closed-loop stability of a pilot-operated valve "
                          "where it is installed (poles, verdict, remedies)")
    stab.add_argument("network", help="EPANET .inp file (the valve carries a pilot card)")
    stab.add_argument("--valve", required=True, metavar="LINK", help="the valve's link id")
    stab.add_argument("--fmax", type=float, default=None,
                      help="highest frequency [Hz] (default: every frequency the transient's "
                      "grid carries, 1/(2·dt))")
    stab.add_argument("--dt", type=float, default=None,
                      help="the time step [s] of the runs the verdict is for (default: the "
                           "automatic dt of the network)")
    stab.add_argument("--friction", default="steady",
                      choices=["steady", "none", "laminar", "unsteady"])
    stab.add_argument("--remedies", action="store_true",
                      help="also rank card changes by what they do to the growth rate")
    stab.set_defaults(func=_stability)

    opt = sub.add_parser("optimise", help="optimise a valve design per network location "
                         "(a study TOML: DOE, dask simulations, surrogate, verified front)")
    opt.add_argument("study", help="study TOML file (see hydronet.optimise.study)")
    opt.add_argument("--out", required=True, help="output folder (reruns resume from it)")
    opt.add_argument("--scheduler", default=None, help="address of a dask scheduler "
                     "(default: a local cluster)")
    opt.add_argument("--workers", type=int, default=None,
                     help="local worker processes (default: the machine's cores)")
    opt.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    opt.set_defaults(func=_optimise)
    return p


def _optimise(args) -> int:
    # deferred: CLI start-up (optimise: its layer, output_folders, matplotlib)
    from hydronet.optimise.driver import run_study
    from hydronet.output_folders import check_output_folder
    from hydronet.report.optimise_plots import study_figures

    check_output_folder(args.out, resume=True)
    res = run_study(args.study, args.out, workers=args.workers, scheduler=args.scheduler,
                    progress=not args.no_progress, figures=study_figures)
    out = Path(args.out)
    if not any(res.evaluations.get("simulation_ok", [])):
        _error(f"no evaluation of the study succeeded ({len(res.failures)} failed "
               f"simulations); their errors are listed in {out / 'failures.csv'}")
        return EXIT_ERROR
    for _, row in res.per_node.iterrows():
        print(f"{row['location']}: {row['status']}")
    if len(res.failures):
        print(f"{len(res.failures)} failed evaluations, listed in {out / 'failures.csv'}")
    print(f"wrote {out}/pareto.csv, per_node.csv, surrogate_metrics.csv and figures "
          f"({res.computed} evaluations simulated, {res.reused} reused)")
    return 0


def _run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tend", type=float, default=20.0, help="simulated time [s]")
    p.add_argument("--dt", type=float, default=None, help="time step [s] (default: auto)")
    p.add_argument("--wave-speed", type=float, default=1200.0, help="m/s (default 1200)")
    p.add_argument("--demand-model", default="fixed", choices=["fixed", "orifice"])
    p.add_argument("--out", required=True, help="output folder (replaced, once the new "
                   "results are complete, if it holds earlier results)")
    p.add_argument("--csv", action="store_true", help="write CSV instead of Parquet")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    _units_option(p)


def _start_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--start-at", metavar="TIME", default=None,
                   help=f"take {what} from the .inp's extended-period (EPANET) run at this "
                        f"time of it: HH:MM, HH:MM:SS or seconds (patterns, tank levels and "
                        f"controls of that time; default: EPANET's snapshot at 0:00)")


def _start_time(args) -> float | None:
    """The --start-at time [s] (None without it); InputError naming the flag."""
    return None if args.start_at is None else parse_time(args.start_at, "--start-at")


def _units_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--units", type=str.upper, choices=["SI", "US"], default=None,
                   help="units of what is printed (SI: m, m³/s; US: ft, psi, gpm, ft/s; "
                        "default: the .inp's own flow units); files stay SI")


def _info(args) -> int:
    start = _start_time(args)
    net = hydronet.load(args.network, wave_speed=args.wave_speed)
    print(net.summary())
    state = hydronet.steady(net, at=start)
    if state.time > 0.0:
        print(f"  at {clock(state.time)} of the extended-period run")
    p = state.head - net.nodes["elevation"]
    junctions = net.nodes.index[net.nodes["type"] == "junction"]
    print(f"  steady: total demand {state.demand[junctions].sum() * 1000:.1f} L/s, "
          f"pressure {p[junctions].min():.1f}–{p[junctions].max():.1f} m")
    grid = make_grid(net.pipes["length"], net.pipes["wave_speed"], args.dt)
    print("  grid: " + grid.report())
    return 0


def _ids(text: str | None) -> list[str] | None:
    """Comma-separated ids (None: not given)."""
    if text is None:
        return None
    return [part.strip() for part in text.split(",") if part.strip()]


def _flag_events(args) -> list[dict]:
    """The events of the short flags (--close, --open, --trip, --burst) as parsed event
    tables of the one event vocabulary (``hydronet.transient.event_kinds``)."""
    tables = []
    for kind, links, final in (("close_valve", args.close, 0.0), ("open_valve", args.open, 1.0)):
        tables += [dict(kind=kind, link=link, start_s=args.start, duration_s=args.duration,
                        final=final if args.final is None else args.final, law=args.law,
                        exponent=args.exponent) for link in links]
    tables += [dict(kind="trip_pump", pump=pump, at_s=args.at) for pump in args.trip]
    tables += [dict(kind="burst", node=node, start_s=args.burst_start,
                    duration_s=args.burst_duration, coeff_m3s_per_sqrt_m=args.coeff)
               for node in args.burst]
    flags = {"close_valve": "--close", "open_valve": "--open", "trip_pump": "--trip",
             "burst": "--burst"}
    out = []
    for table in tables:
        try:
            out.append(parse_event(table, args.tend))
        except HydronetError as exc:
            raise HydronetError(f"{flags[table['kind']]}: {exc}") from None
    return out


def _surge(args) -> int:
    # deferred: CLI start-up (output_folders: only commands that write load it)
    from hydronet.output_folders import check_output_folder

    start = _start_time(args)
    out = check_output_folder(args.out)
    net = hydronet.load(args.network, wave_speed=args.wave_speed)
    limits = _limits(net, args.limits)
    if args.record_every < 1:
        raise hydronet.InputError(f"--record-every must be a positive number of steps, got "
                                  f"{args.record_every}")
    options = dict(allow_coarse=True) if args.allow_coarse else {}
    sim = hydronet.Transient(net, dt=args.dt, duration=args.tend,
                             demand_model=args.demand_model, friction=args.friction,
                             cavitation=args.cavitation, temperature=args.temperature,
                             record_every=args.record_every, start_at=start,
                             controls=not args.no_controls,
                             short_pipes=args.short_pipes,
                             wave_speed_tolerance=args.wave_speed_tolerance,
                             threads=args.threads, **options)
    if not (args.close or args.open or args.trip or args.burst or args.event
            or sim.timed_controls):
        raise hydronet.InputError("surge needs an event: --close, --open, --trip, --burst or "
                                  "--event (or a time control of the .inp within the run)")
    nodes, links = _ids(args.record), _ids(args.record_links)
    if nodes is not None or links is not None:
        sim.record(nodes=nodes or [], links=links or [])
    if limits is not None:  # the engine tallies the interior points against them
        sim.watch_limits(limits=limits)
    for spec in args.device:
        node, _, rest = spec.partition("=")
        card, *pairs = rest.split(",")
        try:
            params = {k: float(v) for k, v in (pair.split("=", 1) for pair in pairs)}
        except ValueError:
            raise hydronet.InputError(f"--device {spec!r}: expected NODE=CARD[,KEY=VALUE...] "
                                      f"with numeric values") from None
        sim.add_device(node, card, **params)
    for spec in args.blockage:
        sim.blockage(*_blockage(spec))
    for event in _flag_events(args) + [parse_cli_event(e, args.tend) for e in args.event]:
        apply_event(sim, event)
    return _run_and_write(net, sim, out, not args.no_progress, args.csv, args.units, limits,
                          report=args.report)


def _blockage(spec: str) -> tuple:
    """(pipe, at, zeta, area_ratio) of ``--blockage PIPE@DISTANCE:zeta=Z`` (or
    ``area_ratio=M``)."""
    where, _, loss = spec.partition(":")
    pipe, sep, at = where.rpartition("@")
    key, eq, value = loss.partition("=")
    if not (sep and pipe and eq and key in ("zeta", "area_ratio")):
        raise HydronetInputError(f"--blockage {spec!r}: expected PIPE@DISTANCE:zeta=Z or "
                         f"PIPE@DISTANCE:area_ratio=M (e.g. P12@350:zeta=20)")
    try:
        at_m, number = float(at), float(value)
    except ValueError:
        raise HydronetInputError(f"--blockage {spec!r}: the distance and {key} must be "
                         f"numbers") from None
    return (pipe, at_m, number, None) if key == "zeta" else (pipe, at_m, None, number)


def _limits(net, given: str | None) -> dict | None:
    """The acceptance limits of ``--limits`` (read and checked against the network before
    the run, so that a bad file writes nothing): a file's ``[limits]``, {} for the
    sidecar's own (``--limits`` without a file), None without the option."""
    if given is None:
        return None
    if given == "":
        return {}

    limits = read_limits_file(given)
    check_limit_ids(limits, given, net.pipes.index, net.nodes.index)
    return limits


def _html_out(path: str) -> Path:
    """The report file to write: its folder must exist, it must not be a folder."""
    out = Path(path)
    if out.is_dir():
        raise HydronetError(f"--out {out}: is a folder, expected an .html file name")
    if not out.parent.is_dir():
        raise HydronetError(f"--out {out}: no folder {out.parent}")
    return out


def _report(args) -> int:
    # deferred: CLI start-up (report: plotly, matplotlib)
    from hydronet.report.html import load_run, write_report

    out = _html_out(args.out)
    res, net = load_run(args.run, network=args.network)
    write_report(res, out, net=net, limits=args.limits, units=args.units)
    print(f"wrote {out} (the report of {args.run}, {out.stat().st_size / 1e6:.1f} MB)")
    return 0


def _compare(args) -> int:
    # deferred: CLI start-up (compare: plotly)
    from hydronet.report.compare import write_comparison
    from hydronet.report.html import load_run

    out = _html_out(args.out)
    a, net = load_run(args.run_a, network=args.network)
    b, _ = load_run(args.run_b, network=args.network or a.settings.get("source"))
    names = (Path(args.run_a).name or str(args.run_a), Path(args.run_b).name or
             str(args.run_b))
    if names[0] == names[1]:
        names = (f"A ({names[0]})", f"B ({names[1]})")
    write_comparison(a, b, out, net=net, names=names, limits=args.limits)
    print(f"wrote {out} ({names[0]} vs {names[1]})")
    return 0


def _demo(args) -> int:
    # deferred: CLI start-up (output_folders: only commands that write load it)
    from hydronet.output_folders import check_output_folder

    out = check_output_folder(args.out)
    path = Path(str(importlib.resources.files("hydronet.networks") / DEMO_NETWORK))
    net = hydronet.load(path)
    print(f"demo: power failure of pump {DEMO_PUMP} at t = 1 s on {DEMO_NETWORK} "
          f"(EPA's example network 3), {DEMO_DURATION:g} s at dt = {DEMO_DT * 1000:g} ms")
    sim = hydronet.Transient(net, dt=DEMO_DT, duration=DEMO_DURATION)
    sim.trip_pump(DEMO_PUMP, at=min(1.0, DEMO_DURATION / 2))
    return _run_and_write(net, sim, out, not args.no_progress, False, args.units,
                          report=True)


def _spectrum(args) -> int:
    # deferred: CLI start-up (spectrum: output_folders, matplotlib)
    from hydronet.output_folders import check_output_folder, staged_folder
    from hydronet.report.spectrum import plot_bode, spectrum_table

    out = check_output_folder(args.out)
    net = hydronet.load(args.network, wave_speed=args.wave_speed)
    net.require_node(args.at)
    if not args.fmax > 0.0:
        raise hydronet.InputError(f"--fmax must be a positive number of Hz, got {args.fmax}")
    if args.points < 3:
        raise hydronet.InputError(f"--points must be at least 3, got {args.points}")
    y = NetworkAdmittance(net, friction=args.friction, demand_model=args.demand_model)
    if y.index(args.at) < 0:
        raise hydronet.InputError(f"{net.name}: node {args.at!r} has a fixed head (a reservoir, "
                                  f"or joined to one by an open device): its impedance is 0")
    z = hydronet.impedance(y, args.at, np.linspace(args.fmax / args.points, args.fmax,
                                                   args.points))
    found = hydronet.resonances(y, args.at, args.fmax)  # its own search, whatever --points
    files = ["spectrum.csv", "resonances.csv", "bode.png"]
    with staged_folder(out) as tmp:
        spectrum_table(z).to_csv(tmp / "spectrum.csv")
        np.savetxt(tmp / "resonances.csv", found, header="frequency_hz", comments="",
                   fmt="%.9g")
        plot_bode(z, tmp / "bode.png", found, title=f"{net.name}: impedance at node {args.at}")
        settings = dict(command="spectrum", network=net.name, source=str(args.network),
                        node=args.at, fmax_hz=args.fmax, points=args.points,
                        friction=args.friction, demand_model=args.demand_model,
                        wave_speed_m_per_s=args.wave_speed, resonances=len(found))
        (tmp / "settings.json").write_text(json.dumps(dict(complete=True, files=files,
                                                           settings=settings), indent=2))
    shown = ", ".join(f"{f:.4g}" for f in found[:12]) + (" …" if len(found) > 12 else "")
    print(f"{len(found)} resonances at node {args.at} up to {args.fmax:g} Hz: {shown or '-'}")
    print(f"wrote {out}/ ({', '.join(files)}, settings.json)")
    return 0


def _stability(args) -> int:
    net = hydronet.load(args.network)
    if args.fmax is not None and not args.fmax > 0.0:
        raise hydronet.InputError(f"--fmax must be a positive number of Hz, got {args.fmax}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        verdict = hydronet.stability(net, args.valve, fmax=args.fmax, friction=args.friction,
                                     dt=args.dt)
        print(f"{net.name}, valve {args.valve}: {verdict.verdict}")
        for pole in verdict.poles[:6]:
            print(f"  pole {pole.real:10.3f} {pole.imag:+10.3f}j 1/s  "
                  f"({abs(pole.imag) / 6.283185307179586:.3f} Hz)")
        if args.remedies:
            fmax = args.fmax
            if fmax is None and args.dt is not None:
                fmax = NYQUIST_SHARE * grid_nyquist(net, args.dt)
            table = remedies(net, args.valve, fmax=fmax)
            print("growth rate [1/s] with each card value x1.25 (up) and /1.25 (down):")
            print(table.to_string(float_format=lambda v: f"{v:.3f}"))
    return 0 if verdict.stable else 3


def _run_and_write(net, sim, out: Path, progress: bool, csv: bool, units: str | None = None,
                   limits: dict | None = None, report: bool = False) -> int:
    """Run ``sim``; write its results and figures (with ``report``, the HTML report too)
    to ``out`` whole (or not at all); print the grid, the chosen time step, the extremes
    (in ``units``, default the .inp's) and the estimated inputs; with ``limits`` (see
    :func:`_limits`) the acceptance verdict and its worst rows, and return
    :data:`EXIT_LIMIT_VIOLATED` on a violation."""
    # deferred: CLI start-up (surge, demo: matplotlib)
    from hydronet.report.map_plots import plot_map
    from hydronet.report.plots import plot_envelope, plot_heads

    res, caught = None, []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default", HydronetWarning)
            res = sim.run(progress=progress)
    finally:  # the run's warnings, one line each; the estimates are listed below instead
        assumed = [] if res is None else res.stats.get("assumed", [])
        for w in caught:
            if not (assumed and issubclass(w.category, AssumptionWarning)):
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)

    def figures(folder: Path) -> list[str]:
        names = []
        nodes = (res.network or net).nodes  # with any virtual junctions inside pipes
        elevation, types = nodes["elevation"], nodes["type"]
        if res.head.shape[1]:
            plot_heads(res, folder / "heads.png", elevation=elevation, node_types=types,
                       vapour_head=vapour_gauge_head(sim.temperature),
                       title=f"{net.name}: pressure at the highest, the lowest and the most "
                             f"affected recorded nodes")
            names.append("heads.png")
        initial = res.head.iloc[0] - elevation[res.head.columns]
        plot_envelope(res, folder / "envelope.png", initial_pressure=initial,
                      node_types=types, title=f"{net.name}: pressure envelope")
        names.append("envelope.png")
        plot_map(res, net, folder / "map.png",
                 violations=[] if acceptance is None else acceptance.violations["element"])
        names.append("map.png")
        if acceptance is not None:
            acceptance.table.to_csv(folder / "acceptance.csv", index=False)
            names.append("acceptance.csv")
        if report:
            # deferred: CLI start-up (surge --report: plotly)
            from hydronet.report.html import write_report

            write_report(res, folder / "report.html", net=net, acceptance=acceptance,
                         units=units)
            names.append("report.html")
        return names

    units = res.units(units)
    acceptance = res.check(limits=limits, units=units) if limits is not None else None
    res.save(out, "csv" if csv else "parquet", also=figures)
    env = res.envelope
    s = res.stats
    if getattr(sim, "start_at", 0.0):
        print(f"start: EPANET's extended-period state at {clock(sim.start_at)}")
    print(f"grid: {sim.grid.report()}")
    if s.get("dt_reason"):
        print(s["dt_reason"])
    print(f"run: {s['n_steps']} steps x {s['n_points']} points in {s['wall_s']:.2f} s "
          f"({s['point_steps_per_s']:.3g} point-steps/s)")
    print(_extremes_line(net, sim.steady_state.head, env, units))
    if getattr(sim, "cavitation", None):
        cavitating = res.cavitating()
        if cavitating:
            print(f"column separation at {len(cavitating)} nodes/pipes, longest at vapour: "
                  f"{', '.join(cavitating[:5])}")
    if assumed:
        print(f"estimated inputs ({len(assumed)}, not given in the network; listed in "
              f"settings.json):")
        for line in _assumption_lines(assumed):
            print("  " + line)
    if len(res.events):
        print(f"controls fired ({len(res.events)}, in settings.json):")
        for row in res.events.itertuples():
            print(f"  t = {row.time:.4g} s  {row.control} ({row.condition}): {row.action}")
    saved = sorted(p.name for p in out.iterdir())
    print(f"wrote {out}/ ({', '.join(saved)})")
    if acceptance is None:
        return 0
    print(f"acceptance: {acceptance.verdict}")
    for line in acceptance.lines(WORST_ROWS):
        print("  " + line)
    for note in acceptance.unchecked:
        print(f"  not checked: {note}")
    return 0 if acceptance.passed else EXIT_LIMIT_VIOLATED


def _extremes_line(net, initial_head, env, units: str = "SI") -> str:
    """The largest rise and drop of pressure at the junctions, where and when
    (:func:`hydronet.transient.summary.extremes_line`), in ``units``."""
    return extremes_line(net.nodes["type"], initial_head, env, units)


GROUPED_ASSUMPTIONS = 3  # more estimates of one quantity than this print as one line


def _assumption_lines(assumed: list[dict]) -> list[str]:
    """One line per estimate; a quantity estimated for many elements (the friction factor
    of pipes without steady flow) as one line naming the elements and the value range."""
    by_quantity: dict[str, list[dict]] = {}
    for item in assumed:
        by_quantity.setdefault(str(item.get("quantity", "?")), []).append(item)
    lines = []
    for quantity, items in by_quantity.items():
        if len(items) <= GROUPED_ASSUMPTIONS:
            lines += [_assumption(item) for item in items]
            continue
        values = [v for v in (item.get("value") for item in items)
                  if isinstance(v, int | float) and not isinstance(v, bool)]
        ids = ", ".join(str(item.get("element", "?")) for item in items[:8])
        more = f" and {len(items) - 8} more" if len(items) > 8 else ""
        span = f" = {min(values):.4g} … {max(values):.4g}" if values else ""
        unit = f" {items[0]['unit']}" if items[0].get("unit") else ""
        basis = f" ({items[0]['basis']})" if items[0].get("basis") else ""
        lines.append(f"{len(items)} elements ({ids}{more}): {quantity}{span}{unit}{basis}")
    return lines


def _assumption(item: dict) -> str:
    """One estimated input: ``element: quantity = value unit (basis)``."""
    value = item.get("value")
    shown = f"{value:.4g}" if isinstance(value, int | float) and not isinstance(value, bool) \
        else str(value)
    unit = f" {item['unit']}" if item.get("unit") else ""
    basis = f" ({item['basis']})" if item.get("basis") else ""
    return f"{item.get('element', '?')}: {item.get('quantity', '?')} = {shown}{unit}{basis}"


if __name__ == "__main__":
    sys.exit(main())
