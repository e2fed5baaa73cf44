"""Reproduce the source paper's pilot-valve results on its regulating line.

    python examples/reproduce_paper.py --out paper-out [--no-calibrate] [--write-card]

Writes ``paper-out/paper_reproduction.json`` and figures (``flow_response.png``,
``stable_flow.png``):

* ``initial.stable_flow_t_per_h``: stable flow at system inlet pressures 0.7, 1.0, 1.3 and
  1.6 MPa for the initial design (paper: 29.65 -> 31.85 t/h; largest deviation 1.85 t/h,
  6.17 % of 30 t/h);
* ``initial.response``: response time [ms], peak and stable flow [t/h] after the paper's
  input signal, the inlet-pressure step 0.7 -> 1.6 MPa (paper, Table 4: 226.8 ms,
  38.35 t/h, 31.75 t/h), and ``initial.dt_convergence``: the same at dt = 1, 0.5 and
  0.25 ms;
* ``initial.small_signal_stability``: the closed-loop verdict at 0.7 and 1.6 MPa for each
  friction smoothing speed (the smoothed friction's slope at rest is a viscous damping
  that the smoothing speed alone sets), over every frequency the grid carries;
* ``optimised.*``: the same for the paper's optimised design (K1 = 12.5 N/mm, main
  diaphragm D = 97 mm, m = 3.8 kg, K2 = 4.2 N/mm; paper: largest deviation 1.11 t/h, 3.7 %,
  stable 29.94 t/h), and ``optimised.explanation``;
* ``calibration``: the two stages (static: the metering orifice and the pilot seat from the
  two stable flows, root finding; dynamic: the other unknowns from the response time and
  the peak, constrained to be small-signal stable with a margin and to settle), their
  targets, residuals and whether they converged; with ``--no-calibrate`` the card's values
  as shipped.

Without ``--no-calibrate`` the calibration runs (the screening and some 50 evaluations of
5-10 s CPU each; every evaluation is cached in ``paper-out/calibration_cache.json``, so a
rerun is fast);
``--write-card`` writes the calibrated values into ``components/pilot-fcv-dn50.toml``.

Definitions (hydronet.transient.metrics): the flow is the valve's inlet flow in t/h; the
stable flow is the steady flow of the coupled valve-line equilibrium; after the step the
stable value is the flow's mean over the last 0.5 s of the run, the peak is its largest
value after the step, and the response time runs from the step until the flow enters and
stays within ±5 % of its stable value. The step is the inlet reservoir's pressure rising
from 0.7 to 1.6 MPa over 10 ms (the line's inlet-to-valve travel time; a jump within one
time step would leave the MOC's answer depending on dt) at t = 0.2 s, 2 s run at dt = 1 ms,
with a vapour-cavity model (DVCM): the line discharges to atmosphere 9.3 m past the valve,
and the outlet falls to vapour pressure when the valve closes after the step.
"""

from __future__ import annotations

import argparse
import importlib.resources
import json
import re
import warnings
from pathlib import Path

import hydronet
from hydronet.calibrate import calibrate, solve
from hydronet.transient.metrics import step_response
from hydronet.units import m3_per_s_to_t_per_h, mpa_to_head

VALVE, INLET = "V_PILOT", "R_IN"
PRESSURES_MPA = (0.7, 1.0, 1.3, 1.6)
DESIGN_T_PER_H = 30.0
T_STEP, RISE, DURATION, DT = 0.2, 0.01, 2.0, 0.001
CAVITATION = "dvcm"
CONVERGENCE_DTS = (0.001, 0.0005, 0.00025)
PAPER = {
    "initial": {"stable_0.7": 29.65, "stable_1.6": 31.85, "largest_deviation": 1.85,
                "accuracy_percent": 6.17, "response_time_ms": 226.8, "peak": 38.35,
                "stable": 31.75},
    "optimised": {"stable": 29.94, "largest_deviation": 1.11, "accuracy_percent": 3.7,
                  "response_time_ms": 178.5, "peak": 36.20},
}
OPTIMISED = {"main_spring_stiffness_N_per_m": 12500.0, "main_diaphragm_diameter_m": 0.097,
             "main_mass_kg": 3.8, "pilot_spring_stiffness_N_per_m": 4200.0}
# Stage 1, static: the metering orifice sets the flow held, the pilot seat (the area the
# control-chamber pressure pushes the pilot open on) its droop with inlet pressure; the two
# stable flows fix both (Table 1 gives neither).
STATIC_UNKNOWNS = {"orifice_diameter_m": (0.025, 0.060),
                   "pilot_seat_diameter_m": (0.002, 0.016)}
STATIC_TARGETS = {"stable_0.7": (29.65, 0.02), "stable_1.6": (31.85, 0.02)}  # t/h
# Stage 2, dynamic: the unknowns Table 1 does not give that shape the response (the static
# stage is solved again for each candidate, since they move the static balance too).
DYNAMIC_UNKNOWNS = {
    "main_port_width_m": (0.05, 0.157, "log"),  # up to the curtain π·50 mm
    "pilot_port_gain_m2_per_m": (0.001, 0.006, "log"),
    "feed_restriction_diameter_m": (0.0015, 0.0045, "log"),
    "pilot_damping_N_s_per_m": (5.0, 300.0, "log"),
    "main_damping_N_s_per_m": (100.0, 20000.0, "log"),
    "pilot_mass_kg": (0.03, 0.3, "log"),
    "control_chamber_volume_m3": (5e-5, 5e-4, "log"),
}
DYNAMIC_TARGETS = {"response_time_ms": (226.8, 4.5), "peak": (38.35, 0.77)}  # scale 2 %
FRICTION_SMOOTHING = (1e-4, 1e-3, 1e-2)  # m/s: the smoothed friction's slope at rest
STABILITY_MARGIN = 0.5  # 1/s: every closed-loop pole decays at least this fast
# The calibration checks the poles up to CALIBRATION_FMAX (the valve's loop and the line's
# first three modes, which the valve's parameters move); the result is checked again over
# frequencies the grid carries (98 % of 1/(2·DT): 490 Hz), as evaluate_design reports.
CALIBRATION_FMAX = 100.0  # Hz
HUNTING_LIMIT = 0.1  # t/h: the flow's peak-to-peak over the last HUNTING_WINDOW of the run
HUNTING_WINDOW = 0.3  # s
CONSTRAINTS = {"instability": 0.0, "hunting": HUNTING_LIMIT}
SCREEN_STEP = 0.15  # of an unknown's (log) box: the calibration's first trust radius
SCREEN_THRESHOLD = 0.3  # target scales (0.6 % of the paper's figure)
CALIBRATED_NOTE = "calibrated (examples/reproduce_paper.py, {stage} stage)"
HELD_NOTE = "held: screened out by the calibration (an exploratory value)"


def regulating_line(overrides: dict | None = None) -> hydronet.Network:
    """The bundled regulating line with the pilot card's parameters overridden."""
    path = Path(str(importlib.resources.files("hydronet.networks") / "regulating_line.inp"))
    net = hydronet.load(path)
    if overrides:
        net.cards[VALVE] = net.cards[VALVE].with_overrides(overrides, "reproduce_paper")
    return net


def _at_inlet(net: hydronet.Network, mpa: float) -> hydronet.Network:
    net.wn.get_node(INLET).head_timeseries.base_value = mpa_to_head(mpa)
    return net


_EQUILIBRIA: dict = {}  # the last few (network, steady state) pairs, by overrides and MPa


def equilibrium(overrides: dict, mpa: float):
    """(network, steady state) of the coupled valve-line equilibrium at an inlet pressure
    (the last few are kept: the calibration's static stage has just solved the ones its
    dynamic stage needs)."""
    key = (_key(overrides), mpa)
    if key not in _EQUILIBRIA:
        net = _at_inlet(regulating_line(overrides), mpa)
        _EQUILIBRIA[key] = (net, hydronet.steady(net))
        while len(_EQUILIBRIA) > 8:
            _EQUILIBRIA.pop(next(iter(_EQUILIBRIA)))
    return _EQUILIBRIA[key]


def _key(overrides: dict) -> str:
    return repr(sorted((k, float(f"{v:.9g}")) for k, v in overrides.items()))


def stable_flow(overrides: dict, mpa: float) -> float:
    """Steady inlet flow [t/h] of the coupled valve-line equilibrium at an inlet pressure."""
    return _flow(equilibrium(overrides, mpa)[1])


def _flow(state) -> float:
    return m3_per_s_to_t_per_h(state.flow[VALVE])


def _hunting(series) -> float:
    """Peak-to-peak of a flow series [t/h] over its last HUNTING_WINDOW seconds."""
    tail = series[series.index >= series.index[-1] - HUNTING_WINDOW]
    return float(tail.max() - tail.min())


def response(overrides: dict, dt: float = DT, steady_state=None):
    """(StepResponse in t/h and s, flow series [t/h], results) after the inlet step."""
    net = _at_inlet(regulating_line(overrides), 0.7)
    sim = hydronet.Transient(net, dt=dt, duration=DURATION, steady_state=steady_state,
                             cavitation=CAVITATION)
    sim.head_schedule(INLET, [T_STEP, T_STEP + RISE], [mpa_to_head(0.7), mpa_to_head(1.6)])
    res = sim.run()
    flow = res.flow[VALVE].map(m3_per_s_to_t_per_h)
    return step_response(flow, T_STEP), flow, res


def growth_rates(ends: dict, fmax: float | None = None) -> dict:
    """Largest closed-loop growth rate [1/s] at each end pressure (keys of ``ends``:
    MPa -> (network, steady state)) and friction smoothing speed, up to ``fmax`` [Hz]
    (default: every frequency the example's grid carries)."""
    out = {}
    for mpa, (net, state) in ends.items():
        card = net.cards[VALVE]
        for eps in FRICTION_SMOOTHING:
            net.cards[VALVE] = card.with_overrides({"friction_smoothing_m_per_s": eps},
                                                   "reproduce_paper")
            try:
                s = hydronet.stability(net, VALVE, steady_state=state, dt=DT, fmax=fmax)
                out[f"{mpa:.1f}MPa/{eps * 1000:g}mm_s"] = (s.growth_rate, s.frequency_hz,
                                                          s.verdict)
            finally:
                net.cards[VALVE] = card
    return out


# ------------------------------------------------------------------------ calibration
def static_stage(overrides: dict, start: dict | None = None, cache: dict | None = None,
                 jacobian=None):
    """Stage 1: the metering orifice and pilot seat diameters that make the stable flows
    at 0.7 and 1.6 MPa the paper's (hydronet.calibrate.solve, from ``start`` and, when
    given, the Jacobian of a neighbouring solve). ``cache`` (a dict) keeps the evaluations
    per set of other overrides."""
    if cache is not None:
        cache = cache.setdefault(_key(overrides), {})

    def figures(params):
        try:
            return {f"stable_{p}": stable_flow(overrides | params, p) for p in (0.7, 1.6)}
        except hydronet.HydronetError:  # no equilibrium: the valve shuts or hunts
            return {f"stable_{p}": 0.0 for p in (0.7, 1.6)}

    return solve(figures, STATIC_UNKNOWNS, STATIC_TARGETS, start=start, cache=cache,
                 jacobian=jacobian)


class DynamicStage:
    """Stage 2's figures of a candidate (the dynamic unknowns): the static stage solved for
    it, then the response after the step, the stability margins and the hunting. Failing
    candidates get figures that break the constraints."""

    def __init__(self, base: dict, static_start: dict, cache: dict, verbose: bool = False):
        self.base, self.static_start, self.cache = base, dict(static_start), cache
        self.verbose, self.jacobian = verbose, None

    def __call__(self, params: dict) -> dict:
        overrides = self.base | params
        done = self.cache.setdefault("dynamic", {})
        if _key(overrides) not in done:
            done[_key(overrides)] = self._figures(overrides)
        return done[_key(overrides)]

    def _figures(self, overrides: dict) -> dict:
        static = static_stage(overrides, self.static_start,
                              self.cache.setdefault("static", {}), self.jacobian)
        bad = {"response_time_ms": 2000.0, "peak": 100.0, "instability": 50.0,
               "hunting": 50.0, **static.fitted, "static_success": False}
        if not static.success:
            return bad
        self.static_start, self.jacobian = static.fitted, static.jacobian
        overrides |= static.fitted
        try:
            ends = {p: equilibrium(overrides, p) for p in (0.7, 1.6)}
            step, flow, _ = response(overrides, steady_state=ends[0.7][1])
            rates = growth_rates(ends, fmax=CALIBRATION_FMAX)
        except hydronet.HydronetError:
            return bad
        out = {"response_time_ms": step.response_time * 1000.0, "peak": step.peak,
               "instability": max(r[0] for r in rates.values()) + STABILITY_MARGIN,
               "hunting": _hunting(flow), **static.fitted, "static_success": True}
        if self.verbose:
            print("  ", " ".join(f"{k}={v:.4g}" for k, v in overrides.items()), "->",
                  " ".join(f"{k}={out[k]:.4g}" for k in (*DYNAMIC_TARGETS, *CONSTRAINTS)),
                  flush=True)
        return out


def screen(stage, start: dict) -> dict:
    """One-at-a-time screening of the dynamic unknowns: each moved by SCREEN_STEP of its
    (log) box from ``start`` (down when up has no equilibrium); its effect on each target
    in units of the target's scale. Returns {unknown: {figure: effect}}, the start's
    figures under "start"."""
    from hydronet.calibrate import _Space  # the same box mapping as the calibration

    space = _Space(DYNAMIC_UNKNOWNS)
    u0 = space.unit(start)
    figures = {}

    def at(u):
        return stage(space.params(u))

    base = at(u0)
    out = {"start": {k: base[k] for k in (*DYNAMIC_TARGETS, *CONSTRAINTS)}}
    for j, name in enumerate(space.names):
        for sign in (1.0, -1.0):
            u = u0.copy()
            u[j] = min(max(u[j] + sign * SCREEN_STEP, 0.0), 1.0)
            figures = at(u)
            if figures["static_success"]:
                break
        out[name] = {k: (figures[k] - base[k]) / DYNAMIC_TARGETS[k][1]
                     for k in DYNAMIC_TARGETS}
    return out


def calibrate_card(cache_path: Path, evaluations: int) -> tuple[dict, dict]:
    """Both stages from the card's values; returns (fitted overrides, the record).

    The dynamic unknowns are screened first (``screen``); those whose step moves no
    target by SCREEN_THRESHOLD of its scale are held at the card's values."""
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    card = regulating_line().cards[VALVE]
    start = {k: card.params[k] for k in DYNAMIC_UNKNOWNS if k in card.params}
    stage = DynamicStage({}, {k: card.params[k] for k in STATIC_UNKNOWNS}, cache,
                         verbose=True)
    try:
        effects = screen(stage, start)
        kept = [k for k in DYNAMIC_UNKNOWNS
                if max(abs(v) for v in effects[k].values()) >= SCREEN_THRESHOLD]
        held = {k: start[k] for k in DYNAMIC_UNKNOWNS if k not in kept}
        stage.base = held
        dyn = calibrate(stage, {k: DYNAMIC_UNKNOWNS[k] for k in kept}, DYNAMIC_TARGETS,
                        start=start, max_evaluations=evaluations, constraints=CONSTRAINTS)
    finally:
        cache_path.write_text(json.dumps(cache))
    fitted = held | dyn.fitted
    static = static_stage(fitted, {k: dyn.figures[k] for k in STATIC_UNKNOWNS},
                          cache.setdefault("static", {}))
    cache_path.write_text(json.dumps(cache))
    fitted |= static.fitted
    record = {"static": static.as_dict() | {"unknowns": _bounds(STATIC_UNKNOWNS)},
              "dynamic": dyn.as_dict() | {"unknowns": _bounds({k: DYNAMIC_UNKNOWNS[k]
                                                               for k in kept}),
                                          "held_at_card_values": held,
                                          "screening_effect_in_target_scales": effects,
                                          "screening_step": SCREEN_STEP,
                                          "constraints": CONSTRAINTS,
                                          "stability_margin_per_s": STABILITY_MARGIN,
                                          "friction_smoothing_m_per_s":
                                              list(FRICTION_SMOOTHING)},
              "success": bool(static.success and dyn.success)}
    return fitted, record


def _bounds(unknowns: dict) -> dict:
    return {k: list(v) for k, v in unknowns.items()}


def write_card(fitted: dict, held=(), path: Path | None = None) -> Path:
    """Write calibrated values into the card file (the lines ``key = value  # ...``); the
    keys in ``held`` are marked as held by the screening."""
    path = path or Path(str(importlib.resources.files("hydronet.components")
                            / "pilot-fcv-dn50.toml"))
    text = path.read_text()
    for key, value in fitted.items():
        stage = "static" if key in STATIC_UNKNOWNS else "dynamic"
        note = HELD_NOTE if key in held else CALIBRATED_NOTE.format(stage=stage)
        line = f"{key} = {value:.6g}"
        line += " " * max(1, 40 - len(line)) + "# " + note
        text, n = re.subn(rf"(?m)^{re.escape(key)}\s*=.*$", line, text)
        if n != 1:
            raise ValueError(f"{path}: key {key!r} appears {n} times")
    path.write_text(text)
    return path


# ------------------------------------------------------------------------ evaluation
def evaluate_design(overrides: dict) -> tuple[dict, object, object]:
    """Stable flows over the pressure range, the step response (and its convergence with
    dt) and the small-signal verdicts of a design."""
    ends = {p: equilibrium(overrides, p) for p in PRESSURES_MPA}
    flows = {f"{p:.1f}": _flow(state) for p, (_, state) in ends.items()}
    deviation = max(abs(q - DESIGN_T_PER_H) for q in flows.values())
    step, series, res = response(overrides, steady_state=ends[0.7][1])
    convergence = {}
    for dt in CONVERGENCE_DTS:
        s = step if dt == DT else response(overrides, dt=dt, steady_state=ends[0.7][1])[0]
        convergence[f"{dt * 1000:g}ms"] = {"response_time_ms": s.response_time * 1000.0,
                                           "peak_t_per_h": s.peak}
    rates = growth_rates({p: ends[p] for p in (0.7, 1.6)})
    verdicts = {k: {"stable": v[0] < 0.0, "growth_rate_per_s": v[0], "frequency_hz": v[1],
                    "verdict": v[2]} for k, v in rates.items()}
    outlet = res.head["J6"]
    return dict(stable_flow_t_per_h=flows, largest_deviation_t_per_h=deviation,
                accuracy_percent=100.0 * deviation / DESIGN_T_PER_H,
                response=dict(response_time_ms=step.response_time * 1000.0,
                              peak_t_per_h=step.peak, stable_t_per_h=step.stable,
                              hunting_peak_to_peak_t_per_h=_hunting(series),
                              lowest_outlet_head_m=float(outlet.min())),
                dt_convergence=convergence,
                small_signal_stability=verdicts,
                opening_mm={f"{p:.1f}": 1000.0 * float(state.pilots[VALVE][0])
                            for p, (_, state) in ends.items()},
                pilot_opening_mm={
                    f"{p:.1f}": 1000.0 * float(net.cards[VALVE].params["pilot_stroke_m"]
                                               - state.pilots[VALVE][2])
                    for p, (net, state) in ends.items()}), series, res


def one_at_a_time(fitted: dict) -> dict:
    """Stable flow [t/h] at 0.7 and 1.6 MPa with each of the paper's four optimised values
    alone (the others at the initial design)."""
    out = {}
    for key, value in OPTIMISED.items():
        out[key] = {f"{p:.1f}": stable_flow(fitted | {key: value}, p) for p in (0.7, 1.6)}
    return out


def centring_pilot_spring(fitted: dict) -> dict:
    """The pilot spring stiffness [N/m] (everything else the initial design's) whose stable
    flows at 0.7 and 1.6 MPa straddle 30 t/h evenly, and those flows."""
    def figures(params):
        q = [stable_flow(fitted | params, p) for p in (0.7, 1.6)]
        return {"mid": 0.5 * (q[0] + q[1]), "stable_0.7": q[0], "stable_1.6": q[1]}

    found = solve(figures, {"pilot_spring_stiffness_N_per_m": (2000.0, 6000.0)},
                  {"mid": (DESIGN_T_PER_H, 0.01)},
                  start={"pilot_spring_stiffness_N_per_m": 4000.0})
    return {"pilot_spring_stiffness_N_per_m": found.fitted["pilot_spring_stiffness_N_per_m"],
            "stable_flow_t_per_h": {"0.7": found.figures["stable_0.7"],
                                    "1.6": found.figures["stable_1.6"]},
            "success": found.success}


def explain_optimised(initial: dict, optimised: dict, alone: dict, centred: dict) -> str:
    """Why the paper's optimised design does what the model says (from the figures)."""
    q0, q1 = initial["stable_flow_t_per_h"], optimised["stable_flow_t_per_h"]
    shift = {k: v["1.6"] - q0["1.6"] for k, v in alone.items()}
    k2 = "pilot_spring_stiffness_N_per_m"
    others = max(abs(v) for k, v in shift.items() if k != k2)
    return (
        "The flow a pilot-operated FCV holds is set by the pilot's force balance, "
        "ΔP_orifice·A4 = K2·(y0 + y) + k_m2·y + (P3 − P2)·A3: the metering orifice's drop "
        "is held where the sensed force meets the pilot spring. The main spring K1, the "
        "main diaphragm D and the spool mass m only move the main valve's opening and the "
        "control-chamber pressure P3 at which that balance is met: alone, each moves the "
        f"stable flow at 1.6 MPa by at most {others:.2f} t/h. The optimised design's "
        "stiffer pilot spring (K2 4.0 -> 4.2 N/mm) raises the spring's share of the held "
        f"drop by 5 %, and the flow by {shift[k2]:+.2f} t/h at 1.6 MPa; together the four "
        "give "
        f"{q0['0.7']:.2f} -> {q1['0.7']:.2f} t/h at 0.7 MPa and {q0['1.6']:.2f} -> "
        f"{q1['1.6']:.2f} t/h at 1.6 MPa, with the droop nearly unchanged "
        f"({q1['1.6'] - q1['0.7']:.2f} against {q0['1.6'] - q0['0.7']:.2f} t/h: the pilot "
        "seat, which sets it, is not among the four). The whole characteristic moves up, "
        f"away from 30 t/h: largest deviation {optimised['largest_deviation_t_per_h']:.2f} "
        f"t/h ({optimised['accuracy_percent']:.1f} %), not the paper's 1.11 t/h (3.7 %). "
        "The paper's Table 4 has the opposite trend (a stiffer pilot spring lowers its "
        "stable flow: K2 5.72 and 6 N/mm give 24.2 and 24.0 t/h); in a flow controller "
        "whose sensed drop closes the pilot against its spring (the only way round that "
        "regulates: the other way the pilot would open the main valve further as the flow "
        "rose), a stiffer spring holds a larger drop and so more flow. The paper's 1.11 t/h "
        "is about half the droop: the characteristic centred on 30 t/h, which here a "
        f"softer pilot spring gives, K2 = {centred['pilot_spring_stiffness_N_per_m'] / 1000:.2f}"
        f" N/mm: {centred['stable_flow_t_per_h']['0.7']:.2f} -> "
        f"{centred['stable_flow_t_per_h']['1.6']:.2f} t/h, a largest deviation of "
        f"{max(abs(q - DESIGN_T_PER_H) for q in centred['stable_flow_t_per_h'].values()):.2f}"
        " t/h.")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="paper-out")
    parser.add_argument("--no-calibrate", action="store_true",
                        help="use the card's values as they are")
    parser.add_argument("--evaluations", type=int, default=150,
                        help="largest number of dynamic-stage evaluations")
    parser.add_argument("--write-card", action="store_true",
                        help="write the calibrated values into the card file")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", message="Changing the headloss formula")  # wntr
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report: dict = {"paper": PAPER}
    fitted: dict = {}
    card = regulating_line().cards[VALVE]
    if not args.no_calibrate:
        fitted, record = calibrate_card(out / "calibration_cache.json", args.evaluations)
        report["calibration"] = record
        print("calibration:", json.dumps(record, indent=1, default=float))
        if args.write_card:
            print("wrote", write_card(fitted, record["dynamic"]["held_at_card_values"]))
    else:
        report["calibration"] = {
            "ran": False, "note": "the card's values as shipped (calibrated by this script; "
                                  "see docs/pilot-valve.md)",
            "values": {k: card.params[k] for k in (*STATIC_UNKNOWNS, *DYNAMIC_UNKNOWNS)}}
    initial, s_initial, _ = evaluate_design(fitted)
    optimised, s_optimised, _ = evaluate_design(fitted | OPTIMISED)
    optimised["each_change_alone_stable_flow_t_per_h"] = alone = one_at_a_time(fitted)
    optimised["centring_pilot_spring"] = centred = centring_pilot_spring(fitted)
    optimised["explanation"] = explain_optimised(initial, optimised, alone, centred)
    report["initial"], report["optimised"] = initial, optimised
    report["definitions"] = __doc__.split("Definitions")[1].strip()
    (out / "paper_reproduction.json").write_text(json.dumps(report, indent=2, default=float))
    _figures(out, s_initial, s_optimised, initial, optimised)
    print(json.dumps({k: report[k] for k in ("initial", "optimised")}, indent=1,
                     default=float))
    print(f"wrote {out}/paper_reproduction.json, {out}/flow_response.png, "
          f"{out}/stable_flow.png")


def _figures(out: Path, s_initial, s_optimised, initial: dict, optimised: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot((s_initial.index - T_STEP) * 1000, s_initial, label="initial design")
    ax.plot((s_optimised.index - T_STEP) * 1000, s_optimised, label="optimised design")
    stable = initial["response"]["stable_t_per_h"]
    ax.axhspan(0.95 * stable, 1.05 * stable, color="C0", alpha=0.12, label="±5 % band")
    ax.axhline(DESIGN_T_PER_H, color="grey", ls="--", lw=0.8, label="design 30 t/h")
    ax.set_xlim(-50, 1000)
    ax.set_xlabel("time after the inlet step 0.7 -> 1.6 MPa [ms]")
    ax.set_ylabel("valve flow [t/h]")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "flow_response.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, data in (("initial", initial), ("optimised", optimised)):
        flows = data["stable_flow_t_per_h"]
        ax.plot([float(p) for p in flows], list(flows.values()), "o-", label=name)
    ax.plot([0.7, 1.6], [PAPER["initial"]["stable_0.7"], PAPER["initial"]["stable_1.6"]],
            "kx", label="paper, initial")
    ax.set_xlabel("system inlet pressure [MPa]")
    ax.set_ylabel("stable flow [t/h]")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "stable_flow.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
