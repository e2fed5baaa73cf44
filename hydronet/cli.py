"""The ``hydronet`` command: info, surge, demo, spectrum, stability, optimise.

Errors print one line and exit with status 1 (``--traceback`` shows the Python traceback).
"""

from __future__ import annotations

import argparse
import importlib.resources
import sys
import warnings
from pathlib import Path

from hydronet.errors import HydronetError

DEMO_NETWORK = "Net3.inp"
DEMO_PUMP = "335"
VAPOUR_GAUGE_HEAD = -10.1  # m: vapour pressure of water at 20 °C as gauge head at sea level


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hydronet`` command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except HydronetError as exc:
        if args.traceback:
            raise
        print(f"hydronet: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("hydronet: interrupted", file=sys.stderr)
        return 130


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hydronet", description="Pressure transients in whole "
                                "EPANET water networks.")
    p.add_argument("--traceback", action="store_true", help="show tracebacks on errors")
    sub = p.add_subparsers(dest="command")

    info = sub.add_parser("info", help="describe a network, its steady state and grid")
    info.add_argument("network", help="EPANET .inp file")
    info.add_argument("--wave-speed", type=float, default=1200.0, help="m/s (default 1200)")
    info.add_argument("--dt", type=float, default=None, help="time step [s] (default: auto)")
    info.set_defaults(func=_info)

    surge = sub.add_parser("surge", help="simulate a surge event and write results")
    surge.add_argument("network", help="EPANET .inp file")
    _run_options(surge)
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
    ev.add_argument("--coeff", type=float, default=0.01,
                    help="burst orifice coefficient [m³/s per √m]")
    surge.set_defaults(func=_surge)

    demo = sub.add_parser("demo", help=f"pump trip on the bundled {DEMO_NETWORK}")
    demo.add_argument("--out", default="hydronet-demo", help="output folder")
    demo.add_argument("--no-progress", action="store_true")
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
    from hydronet.optimise.driver import run_study

    res = run_study(args.study, args.out, workers=args.workers, scheduler=args.scheduler,
                    progress=not args.no_progress)
    for _, row in res.per_node.iterrows():
        print(f"{row['location']}: {row['status']}")
    if len(res.failures):
        print(f"{len(res.failures)} failed evaluations, listed in {args.out}/failures.csv")
    print(f"wrote {args.out}/pareto.csv, per_node.csv, surrogate_metrics.csv and figures "
          f"({res.computed} evaluations simulated, {res.reused} reused)")
    return 0


def _run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tend", type=float, default=20.0, help="simulated time [s]")
    p.add_argument("--dt", type=float, default=None, help="time step [s] (default: auto)")
    p.add_argument("--wave-speed", type=float, default=1200.0, help="m/s (default 1200)")
    p.add_argument("--demand-model", default="fixed", choices=["fixed", "orifice"])
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--csv", action="store_true", help="write CSV instead of Parquet")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _info(args) -> int:
    import hydronet
    from hydronet.transient.grid import make_grid

    net = hydronet.load(args.network, wave_speed=args.wave_speed)
    print(net.summary())
    state = hydronet.steady(net)
    p = state.head - net.nodes["elevation"]
    junctions = net.nodes.index[net.nodes["type"] == "junction"]
    print(f"  steady: total demand {state.demand[junctions].sum() * 1000:.1f} L/s, "
          f"pressure {p[junctions].min():.1f}–{p[junctions].max():.1f} m")
    grid = make_grid(net.pipes["length"], net.pipes["wave_speed"], args.dt)
    print("  grid: " + grid.report())
    return 0


def _surge(args) -> int:
    import hydronet

    net = hydronet.load(args.network, wave_speed=args.wave_speed)
    if not (args.close or args.open or args.trip or args.burst):
        raise hydronet.InputError("surge needs an event: --close, --open, --trip or --burst")
    sim = hydronet.Transient(net, dt=args.dt, duration=args.tend,
                             demand_model=args.demand_model, friction=args.friction,
                             cavitation=args.cavitation, temperature=args.temperature)
    for spec in args.device:
        node, _, rest = spec.partition("=")
        card, *pairs = rest.split(",")
        try:
            params = {k: float(v) for k, v in (pair.split("=", 1) for pair in pairs)}
        except ValueError:
            raise hydronet.InputError(f"--device {spec!r}: expected NODE=CARD[,KEY=VALUE...] "
                                      f"with numeric values") from None
        sim.add_device(node, card, **params)
    for link in args.close:
        sim.close_valve(link, args.start, args.duration,
                        0.0 if args.final is None else args.final, args.law, args.exponent)
    for link in args.open:
        sim.open_valve(link, args.start, args.duration,
                       1.0 if args.final is None else args.final, args.law, args.exponent)
    for pump in args.trip:
        sim.trip_pump(pump, args.at)
    for node in args.burst:
        sim.burst(node, args.burst_start, args.burst_duration, args.coeff)
    return _run_and_write(net, sim, Path(args.out), not args.no_progress, args.csv)


def _demo(args) -> int:
    import hydronet

    path = Path(str(importlib.resources.files("hydronet.networks") / DEMO_NETWORK))
    net = hydronet.load(path)
    print(f"demo: power failure of pump {DEMO_PUMP} at t = 1 s on {DEMO_NETWORK} "
          f"(EPA's example network 3), 30 s at dt = 2 ms")
    sim = hydronet.Transient(net, dt=0.002, duration=30.0)
    sim.trip_pump(DEMO_PUMP, at=1.0)
    return _run_and_write(net, sim, Path(args.out), not args.no_progress, False)


def _spectrum(args) -> int:
    import numpy as np

    import hydronet
    from hydronet.frequency.admittance import NetworkAdmittance
    from hydronet.report.spectrum import plot_bode, spectrum_table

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
    found = hydronet.resonances(y, args.at, args.fmax, points=args.points, sweep=z)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spectrum_table(z).to_csv(out / "spectrum.csv")
    np.savetxt(out / "resonances.csv", found, header="frequency_hz", comments="", fmt="%.9g")
    plot_bode(z, out / "bode.png", found, title=f"{net.name}: impedance at node {args.at}")
    shown = ", ".join(f"{f:.4g}" for f in found[:12]) + (" …" if len(found) > 12 else "")
    print(f"{len(found)} resonances at node {args.at} up to {args.fmax:g} Hz: {shown or '-'}")
    print(f"wrote {out}/ (spectrum.csv, resonances.csv, bode.png)")
    return 0


def _stability(args) -> int:
    import hydronet
    from hydronet.frequency.stability import remedies

    net = hydronet.load(args.network)
    if args.fmax is not None and not args.fmax > 0.0:
        raise hydronet.InputError(f"--fmax must be a positive number of Hz, got {args.fmax}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        verdict = hydronet.stability(net, args.valve, fmax=args.fmax, friction=args.friction)
        print(f"{net.name}, valve {args.valve}: {verdict.verdict}")
        for pole in verdict.poles[:6]:
            print(f"  pole {pole.real:10.3f} {pole.imag:+10.3f}j 1/s  "
                  f"({abs(pole.imag) / 6.283185307179586:.3f} Hz)")
        if args.remedies:
            table = remedies(net, args.valve, fmax=args.fmax)
            print("growth rate [1/s] with each card value x1.25 (up) and /1.25 (down):")
            print(table.to_string(float_format=lambda v: f"{v:.3f}"))
    return 0 if verdict.stable else 3


def _run_and_write(net, sim, out: Path, progress: bool, csv: bool) -> int:
    from hydronet.report.plots import plot_envelope, plot_heads

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the grid report is printed below instead
        res = sim.run(progress=progress)
    res.to_csv(out) if csv else res.to_parquet(out)
    initial = res.head.iloc[0] - net.nodes["elevation"][res.head.columns]
    plot_heads(res, out / "heads.png", title=f"{net.name}: heads at the most affected nodes")
    plot_envelope(res, out / "envelope.png", initial_pressure=initial,
                  title=f"{net.name}: pressure envelope")
    env = res.envelope
    s = res.stats
    print(f"grid: {sim.grid.report()}")
    print(f"run: {s['n_steps']} steps x {s['n_points']} points in {s['wall_s']:.2f} s "
          f"({s['point_steps_per_s']:.3g} point-steps/s)")
    worst = env["pressure_max"].idxmax()
    low = env["pressure_min"].idxmin()
    print(f"max pressure {env.at[worst, 'pressure_max']:.1f} m at node {worst} "
          f"(t = {env.at[worst, 't_pressure_max']:.3f} s); min pressure "
          f"{env.at[low, 'pressure_min']:.1f} m at node {low} "
          f"(t = {env.at[low, 't_pressure_min']:.3f} s)")
    vapour = env.index[env["pressure_min"] < VAPOUR_GAUGE_HEAD]
    if getattr(sim, "cavitation", None):
        cavitating = res.cavitating()
        if cavitating:
            print(f"column separation at {len(cavitating)} nodes/pipes, longest at vapour: "
                  f"{', '.join(cavitating[:5])}")
    elif len(vapour):
        print(f"warning: {len(vapour)} nodes fall below vapour pressure "
              f"({VAPOUR_GAUGE_HEAD:.1f} m gauge), e.g. {', '.join(vapour[:5])}; the results "
              f"there are not physical without a column-separation model "
              f"(hydronet surge ... --cavitation dvcm)")
    print(f"wrote {out}/ (results, settings.json, heads.png, envelope.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
