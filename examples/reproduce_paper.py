"""Reproduce the source paper's pilot-valve results on its regulating line.

    python examples/reproduce_paper.py --out paper-out [--no-calibrate]

Writes ``paper-out/paper_reproduction.json`` and figures:

* ``initial.stable_flow_t_per_h``: stable flow at system inlet pressures 0.7, 1.0, 1.3 and
  1.6 MPa for the initial design (paper: 29.65 -> 31.85 t/h; largest deviation 1.85 t/h,
  6.17 % of 30 t/h);
* ``initial.response``: response time [ms], peak and stable flow [t/h] after the paper's
  input signal, the inlet-pressure step 0.7 -> 1.6 MPa (paper, Table 4: 226.8 ms,
  38.35 t/h, 31.75 t/h);
* ``optimised.*``: the same for the paper's optimised design (K1 = 12.5 N/mm, main
  diaphragm D = 97 mm, m = 3.8 kg, K2 = 4.2 N/mm; paper: largest deviation 1.11 t/h, 3.7 %);
* ``calibration``: the unknown parameters fitted to the initial design, the targets and the
  residuals.

Definitions (hydronet.transient.metrics): the flow is the valve's inlet flow in t/h; the
stable flow is its mean over the last 0.5 s of the run, or the steady flow of the coupled
valve-network equilibrium; the peak is the largest flow after the step; the response time
runs from the step until the flow enters and stays within ±5 % of its stable value.
"""

from __future__ import annotations

import argparse
import importlib.resources
import json
import warnings
from pathlib import Path

import hydronet
from hydronet.calibrate import calibrate
from hydronet.transient.metrics import step_response
from hydronet.units import m3_per_s_to_t_per_h, mpa_to_head

VALVE, INLET = "V_PILOT", "R_IN"
PRESSURES_MPA = (0.7, 1.0, 1.3, 1.6)
DESIGN_T_PER_H = 30.0
T_STEP, T_AFTER, DT = 0.2, 1.8, 0.001
PAPER = {
    "initial": {"stable_0.7": 29.65, "stable_1.6": 31.85, "largest_deviation": 1.85,
                "accuracy_percent": 6.17, "response_time_ms": 226.8, "peak": 38.35,
                "stable": 31.75},
    "optimised": {"stable": 29.94, "largest_deviation": 1.11, "accuracy_percent": 3.7,
                  "response_time_ms": 178.5, "peak": 36.20},
}
OPTIMISED = {"main_spring_stiffness_N_per_m": 12500.0, "main_diaphragm_diameter_m": 0.097,
             "main_mass_kg": 3.8, "pilot_spring_stiffness_N_per_m": 4200.0}
UNKNOWNS = {  # not in the paper: fitted to its initial design
    "orifice_diameter_m": (0.034, 0.046),
    "pilot_seat_diameter_m": (0.004, 0.016),
    "main_damping_N_s_per_m": (20.0, 5000.0),
    "feed_restriction_diameter_m": (0.001, 0.004),
    "pilot_damping_N_s_per_m": (50.0, 10000.0),
    "pilot_mass_kg": (0.05, 0.5),
    "control_chamber_volume_m3": (5e-5, 5e-4),
}
TARGETS = {  # figure: (paper value, scale of the residual)
    "stable_0.7": (29.65, 0.3), "stable_1.6": (31.85, 0.3),
    "response_time_ms": (226.8, 20.0), "peak": (38.35, 0.5),
    # the valve must come to rest after the step: the flow's peak-to-peak [t/h] over the
    # last 0.3 s of the run (a hunting valve never meets the paper's figures)
    "hunting": (0.0, 0.1),
    # and be stable at rest (small-signal): the largest real part of the closed-loop poles
    # (hydronet.stability) above -STABILITY_MARGIN [1/s], at the lowest and highest inlet
    # pressure
    "instability_0.7": (0.0, 0.05), "instability_1.6": (0.0, 0.05),
}
STABILITY_MARGIN = 0.5  # 1/s
HUNTING_WINDOW = 0.3  # s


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


def equilibrium(overrides: dict, mpa: float):
    """(network, steady state) of the coupled valve-line equilibrium at an inlet pressure."""
    net = _at_inlet(regulating_line(overrides), mpa)
    return net, hydronet.steady(net)


def stable_flow(overrides: dict, mpa: float) -> float:
    """Steady inlet flow [t/h] of the coupled valve-line equilibrium at an inlet pressure."""
    return _flow(equilibrium(overrides, mpa)[1])


def _flow(state) -> float:
    return m3_per_s_to_t_per_h(state.flow[VALVE])


def _hunting(series) -> float:
    """Peak-to-peak of a flow series [t/h] over its last HUNTING_WINDOW seconds."""
    tail = series[series.index >= series.index[-1] - HUNTING_WINDOW]
    return float(tail.max() - tail.min())


def response(overrides: dict, mpa_from: float = 0.7, mpa_to: float = 1.6):
    """(StepResponse in t/h and s, flow series [t/h]) after the inlet-pressure step."""
    net = _at_inlet(regulating_line(overrides), mpa_from)
    sim = hydronet.Transient(net, dt=DT, duration=T_STEP + T_AFTER)
    sim.head_schedule(INLET, [T_STEP, T_STEP], [mpa_to_head(mpa_from), mpa_to_head(mpa_to)])
    res = sim.run()
    flow = res.flow[VALVE].map(m3_per_s_to_t_per_h)
    return step_response(flow, T_STEP), flow, res


def figures(overrides: dict) -> dict:
    """The calibration figures of a design (penalised where the valve cannot settle)."""
    try:
        ends = {p: equilibrium(overrides, p) for p in (0.7, 1.6)}
        out = {f"stable_{p}": _flow(state) for p, (_, state) in ends.items()}
        step, flow, _ = response(overrides)
    except hydronet.HydronetError:
        return {name: 1e3 for name in TARGETS}
    for p, (net, state) in ends.items():
        try:
            growth = hydronet.stability(net, VALVE, steady_state=state).growth_rate
        except hydronet.HydronetError:
            growth = 10.0
        out[f"instability_{p}"] = max(0.0, growth + STABILITY_MARGIN)
    out.update(response_time_ms=step.response_time * 1000.0, peak=step.peak,
               hunting=_hunting(flow))
    return out


def evaluate_design(overrides: dict) -> dict:
    """Stable flows over the pressure range and the step response of a design."""
    ends = {p: equilibrium(overrides, p) for p in PRESSURES_MPA}
    flows = {f"{p:.1f}": _flow(state) for p, (_, state) in ends.items()}
    deviation = max(abs(q - DESIGN_T_PER_H) for q in flows.values())
    step, series, res = response(overrides)
    verdicts = {}
    for p in (PRESSURES_MPA[0], PRESSURES_MPA[-1]):
        net, state = ends[p]
        s = hydronet.stability(net, VALVE, steady_state=state)
        verdicts[f"{p:.1f}"] = dict(stable=s.stable, growth_rate_per_s=s.growth_rate,
                                    frequency_hz=s.frequency_hz, verdict=s.verdict)
    return dict(stable_flow_t_per_h=flows, largest_deviation_t_per_h=deviation,
                accuracy_percent=100.0 * deviation / DESIGN_T_PER_H,
                response=dict(response_time_ms=step.response_time * 1000.0,
                              peak_t_per_h=step.peak, stable_t_per_h=step.stable,
                              hunting_peak_to_peak_t_per_h=_hunting(series)),
                small_signal_stability=verdicts), series, res


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="paper-out")
    parser.add_argument("--no-calibrate", action="store_true",
                        help="use the card's values as they are")
    parser.add_argument("--evaluations", type=int, default=150)
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report: dict = {"paper": PAPER}
    fitted: dict = {}
    if not args.no_calibrate:
        card = regulating_line().cards[VALVE]
        start = {k: card.params[k] for k in UNKNOWNS}
        cal = calibrate(figures, UNKNOWNS, TARGETS, start=start,
                        max_evaluations=args.evaluations, method="nelder-mead")
        fitted = cal.fitted
        report["calibration"] = cal.as_dict() | {"unknowns": {k: list(v) for k, v in
                                                              UNKNOWNS.items()}}
        print("calibration:", json.dumps(cal.as_dict(), indent=1))
    initial, s_initial, _ = evaluate_design(fitted)
    optimised, s_optimised, _ = evaluate_design(fitted | OPTIMISED)
    report["initial"], report["optimised"] = initial, optimised
    report["definitions"] = __doc__.split("Definitions")[1].strip()
    (out / "paper_reproduction.json").write_text(json.dumps(report, indent=2))
    _figures(out, s_initial, s_optimised, initial, optimised)
    print(json.dumps({k: report[k] for k in ("initial", "optimised")}, indent=1))
    print(f"wrote {out}/paper_reproduction.json, {out}/flow_response.png, "
          f"{out}/stable_flow.png")


def _figures(out: Path, s_initial, s_optimised, initial: dict, optimised: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot((s_initial.index - T_STEP) * 1000, s_initial, label="initial design")
    ax.plot((s_optimised.index - T_STEP) * 1000, s_optimised, label="optimised design")
    ax.axhline(DESIGN_T_PER_H, color="grey", ls="--", lw=0.8, label="design 30 t/h")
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
