"""Stability of a pilot-operated valve where it is installed: predicted by the linear
analysis, confirmed by the transient engine, and the remedy the analysis suggests.

    python examples/stability_study.py --out stability-out

The valve is the paper's DN50 flow-control valve with the card values first calibrated to
the paper's stable flows on the paper's full-curtain ports (``DESIGN`` below: stability was
not part of that calibration; the card as shipped has a cage window and a V-port pilot and
is stable on the line, which the report also gives).

1. On a test bench that holds its port pressures (5 cm connections to two reservoirs) it is
   stable.
2. Installed on the paper's regulating line (22.6 m of DN50 pipe, cut-off and ball valves)
   it is not: between about 4.5 and 17 Hz the valve's admittance has a negative real part
   (it feeds energy into the flow), and the water column's inertance resonates with the
   valve's apparent compliance inside that band. ``hydronet.stability`` finds the growing
   pole (searching every frequency the transient's grid carries).
3. The transient engine, started at rest with a 1 cm inlet blip, grows an oscillation at the
   predicted frequency and rate, which the stops and friction bound into a limit cycle.
4. ``hydronet.frequency.stability.remedies`` ranks card changes by what they do to the
   growth rate; the best one is applied and checked again by both views.

Writes ``stability.json`` and ``stability.png`` (the valve's admittance against frequency
with the line's resonance marked, and the flow at the valve in both transient runs).
"""

from __future__ import annotations

import argparse
import importlib.resources
import json
import tempfile
import warnings
from pathlib import Path

import numpy as np

import hydronet
from hydronet.elements import pilot_valve
from hydronet.frequency.stability import NYQUIST_SHARE, grid_nyquist, remedies
from hydronet.transient.metrics import oscillation
from hydronet.units import G, m3_per_s_to_t_per_h

T_PER_H = m3_per_s_to_t_per_h(1.0)  # t/h per m³/s

VALVE = "V_PILOT"
DESIGN = {"orifice_diameter_m": 0.03969, "pilot_seat_diameter_m": 0.00601,
          "main_damping_N_s_per_m": 147.6, "feed_restriction_diameter_m": 0.00229,
          "pilot_damping_N_s_per_m": 200.0, "pilot_mass_kg": 0.2,
          "control_chamber_volume_m3": 3.0e-4,
          # the paper's curtains: a window as wide as π·50 mm, a pilot gain of π·d0
          "main_port_width_m": np.pi * 0.050, "pilot_port_gain_m2_per_m": np.pi * 0.00601}
REMEDY_FACTOR = 1.6
MAX_CHANGES = 3


def line(overrides: dict) -> hydronet.Network:
    path = Path(str(importlib.resources.files("hydronet.networks") / "regulating_line.inp"))
    net = hydronet.load(path)
    net.cards[VALVE] = net.cards[VALVE].with_overrides(overrides, "stability_study")
    return net


def bench(net: hydronet.Network, state: hydronet.SteadyState, folder: Path):
    """The valve between two reservoirs 5 cm away, at the port heads it has on the line."""
    row = net.valves.loc[VALVE]
    path = folder / "bench.inp"
    path.write_text(f"""[TITLE]
test bench
[JUNCTIONS]
J5  0  0
J6  0  0
[RESERVOIRS]
R_IN   {state.head[row.start] + 0.001:.4f}
R_OUT  {state.head[row.end] - 0.001:.4f}
[PIPES]
P_IN   R_IN  J5     0.05  50  0.05  0  Open
P_OUT  J6    R_OUT  0.05  50  0.05  0  Open
[VALVES]
{VALVE}  J5  J6  50  FCV  8.33  0
[OPTIONS]
Units LPS
Headloss D-W
[END]
""")
    out = hydronet.load(path)
    out.cards[VALVE] = net.cards[VALVE]
    return out


def moc_growth(net: hydronet.Network, duration: float = 3.0):
    """Valve flow after a 1 cm inlet blip at 0.05 s; growth rate [1/s] and frequency [Hz]
    fitted in the linear range (0.15-0.5 s)."""
    sim = hydronet.Transient(net, dt=0.001, duration=duration)
    sim.head_schedule("R_IN", [0.05, 0.06, 0.07], [71.5, 71.51, 71.5])
    q = sim.run().flow[VALVE]
    found = oscillation(q, 0.15, 0.5)
    return q, found.growth_rate, found.frequency_hz


def envelope_rate(q, early=(0.5, 1.0), late=(2.0, 2.5)) -> float:
    """Growth rate [1/s] of a flow series' oscillation from its peak-to-peak in two windows
    [s] (for a mode that decays slowly: too few zero crossings for ``oscillation``)."""
    a, b = np.ptp(q.loc[early[0]:early[1]]), np.ptp(q.loc[late[0]:late[1]])
    return float(np.log(b / a) / (0.5 * (late[0] + late[1] - early[0] - early[1])))


def valve_admittance(net, state, freqs):
    row = net.valves.loc[VALVE]
    card = net.cards[VALVE]
    par = pilot_valve.parameters(card.model, card.params)
    el = net.nodes["elevation"]
    p1 = pilot_valve.pressure_of(state.head[row.start], el[row.start], par)
    p2 = pilot_valve.pressure_of(state.head[row.end], el[row.end], par)
    model = pilot_valve.linearise(par, state.pilots[VALVE], p1, p2)
    return pilot_valve.port_admittance(model, 2j * np.pi * freqs, par[pilot_valve.RHO] * G)


def run(out: Path) -> dict:
    warnings.filterwarnings("ignore", message="Changing the headloss formula")  # wntr
    out.mkdir(parents=True, exist_ok=True)
    net = line(DESIGN)
    state = hydronet.steady(net)
    report: dict = {"design": DESIGN}
    band = NYQUIST_SHARE * grid_nyquist(net)  # Hz: what the line's grid carries
    with tempfile.TemporaryDirectory() as tmp:  # the bench over the same band
        report["on_bench"] = hydronet.stability(bench(net, state, Path(tmp)), VALVE,
                                                fmax=band).verdict
    installed = hydronet.stability(net, VALVE, steady_state=state)
    report["on_line"] = installed.verdict
    report["card_as_shipped_on_line"] = hydronet.stability(line({}), VALVE).verdict
    q_before, growth, freq = moc_growth(net)
    report["transient_engine"] = {
        "growth_rate_per_s": growth, "frequency_hz": freq,
        "limit_cycle_peak_to_peak_t_per_h": float(np.ptp(q_before.loc[2.0:]) * T_PER_H)}
    # greedy: apply the most stabilising single change until every pole is stable
    fixed, changes, verdict = dict(DESIGN), [], installed
    report["remedies"] = []
    for _ in range(MAX_CHANGES):
        current = line(fixed)
        table = remedies(current, VALVE, factor=REMEDY_FACTOR)
        report["remedies"].append(table.to_dict(orient="index"))
        key, side = min(((k, d) for k in table.index for d in ("growth_up", "growth_down")),
                        key=lambda kd: np.nan_to_num(table.loc[kd[0], kd[1]], nan=1e9))
        factor = REMEDY_FACTOR if side == "growth_up" else 1.0 / REMEDY_FACTOR
        fixed[key] = current.cards[VALVE].params[key] * factor
        changes.append(f"{key} x {factor:.3g}")
        verdict = hydronet.stability(line(fixed), VALVE)
        if verdict.stable:
            break
    fixed_net = line(fixed)
    report["remedy"] = {"changes": changes, "verdict": verdict.verdict}
    q_after, _, _ = moc_growth(fixed_net)
    report["remedy"]["transient_growth_rate_per_s"] = envelope_rate(q_after)
    report["remedy"]["final_peak_to_peak_t_per_h"] = float(np.ptp(q_after.loc[2.0:]) * T_PER_H)
    (out / "stability.json").write_text(json.dumps(report, indent=2, default=float))
    _plot(out / "stability.png", net, state, installed, q_before, q_after, report)
    return report


def _plot(path, net, state, installed, q_before, q_after, report) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    freqs = np.linspace(0.2, 40.0, 400)
    y = valve_admittance(net, state, freqs)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7))
    a1.plot(freqs, y[:, 0, 0].real * 1e6, label="Re Y_inlet [1e-6 m²/s]")
    a1.plot(freqs, y[:, 0, 0].imag * 1e6, label="Im Y_inlet [1e-6 m²/s]")
    a1.axhline(0.0, color="k", lw=0.6)
    a1.axvline(installed.frequency_hz, color="r", ls="--",
               label=f"growing mode {installed.frequency_hz:.2f} Hz")
    a1.set_xlabel("frequency [Hz]")
    a1.set_title("the valve's small-signal admittance (negative real part: it feeds energy)")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.plot(q_before.index, q_before * T_PER_H, label="as calibrated to the stable flows")
    a2.plot(q_after.index, q_after * T_PER_H,
            label="remedy: " + ", ".join(report["remedy"]["changes"]))
    a2.set_xlabel("time [s] (1 cm inlet blip at 0.05 s)")
    a2.set_ylabel("valve flow [t/h]")
    a2.legend()
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="stability-out")
    args = parser.parse_args(argv)
    report = run(Path(args.out))
    print(json.dumps({k: v for k, v in report.items() if k != "remedies"}, indent=1,
                     default=float))
    print(f"wrote {args.out}/stability.json and {args.out}/stability.png")


if __name__ == "__main__":
    main()
