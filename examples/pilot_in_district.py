"""A pilot-operated pressure-reducing valve at a district inlet, disturbed by a pump trip
elsewhere in the network — and the same valve on an isolated branch.

    python examples/pilot_in_district.py --out district-out [--valve ~@RV-5] [--trip ~@Pump-10]

The EPANET PRV ``--valve`` of the bundled ky10 network (a real 1,043-pipe system with 13
pumps and 5 PRVs) becomes the pilot-operated PRV of card ``pilot-prv-dn50``, its pilot
spring set to hold the PRV's EPANET setting. Pump ``--trip`` loses power at t = 1 s: by
default ~@Pump-10, the booster that lifts the district's supply to the PRV's inlet (a trip
of ~@Pump-7, 15 links away, moves the PRV's inlet by only 1 m).

The same valve is then put on an isolated branch — a reservoir, 1 m of pipe, the valve,
1 m of pipe, a fixed demand equal to the valve's steady flow — and its inlet head is driven
with the inlet-head history the valve saw in the network. Both runs start from the valve's
own equilibrium. What differs is what the network does downstream of the valve: the
district's storage, demands and reflections answer every move of the valve; on the branch
nothing does.

Writes ``district.json`` (stability verdicts, extremes of flow, opening and outlet pressure
in both places) and ``district.png`` (valve flow, main-valve opening and outlet pressure
against time, network vs branch).
"""

from __future__ import annotations

import argparse
import importlib.resources
import json
import tempfile
import warnings
from pathlib import Path

import hydronet
from hydronet.network.catalogue import assign

CARD = "pilot-prv-dn50"
T_TRIP = 1.0


def district(valve: str) -> hydronet.Network:
    """ky10 with its PRV ``valve`` made pilot-operated."""
    net = hydronet.load(Path(str(importlib.resources.files("hydronet.networks") / "ky10.inp")))
    if valve not in net.valves.index or net.valves.loc[valve, "valve_type"] != "PRV":
        raise hydronet.InputError(f"ky10: {valve!r} is not a PRV (PRVs: "
                                  f"{', '.join(net.valves.index)})")
    assign(net, valve, CARD)
    return net


def branch(net: hydronet.Network, valve: str, state: hydronet.SteadyState,
           folder: Path) -> hydronet.Network:
    """The valve alone: reservoir at its steady inlet head, 1 m pipes, a fixed demand."""
    row = net.valves.loc[valve]
    z_in, z_out = net.nodes.at[row.start, "elevation"], net.nodes.at[row.end, "elevation"]
    flow_lps = state.flow[valve] * 1000.0
    setting_m = row.setting
    text = f"""[TITLE]
{valve} of ky10 on an isolated branch
[JUNCTIONS]
J_IN   {z_in}   0
J_OUT  {z_out}  0
J_D    {z_out}  {flow_lps}
[RESERVOIRS]
R_UP   {state.head[row.start]}
[PIPES]
P_UP   R_UP   J_IN  1  100  0.05  0  Open
P_DN   J_OUT  J_D   1  100  0.05  0  Open
[VALVES]
V  J_IN  J_OUT  50  PRV  {setting_m}  0
[OPTIONS]
Units LPS
Headloss D-W
[END]
"""
    path = folder / "branch.inp"
    path.write_text(text)
    alone = hydronet.load(path)
    alone.cards["V"] = net.cards[valve]  # the very card (and spring setting) of the valve
    return alone


def run(valve: str, trip: str, duration: float, dt: float, out: Path) -> dict:
    warnings.simplefilter("ignore")
    out.mkdir(parents=True, exist_ok=True)
    net = district(valve)
    if trip not in net.pumps.index:
        raise hydronet.InputError(f"ky10: no pump {trip!r}")
    state = hydronet.steady(net)
    row = net.valves.loc[valve]
    report: dict = {"valve": valve, "card": CARD, "trip": trip,
                    "setting_m": float(row.setting),
                    "steady": {"flow_l_per_s": float(state.flow[valve] * 1000.0),
                               "inlet_pressure_m": _pressure(net, state.head, row.start),
                               "outlet_pressure_m": _pressure(net, state.head, row.end)}}
    report["stability_in_network"] = hydronet.stability(net, valve, state).verdict

    sim = hydronet.Transient(net, dt=dt, duration=duration, steady_state=state)
    sim.trip_pump(trip, at=T_TRIP)
    sim.record(nodes=[row.start, row.end], links=[valve])
    res = sim.run()
    in_network = _series(res, net, valve, row.start, row.end)

    with tempfile.TemporaryDirectory() as tmp:
        alone = branch(net, valve, state, Path(tmp))
        alone_state = hydronet.steady(alone)
        report["stability_on_branch"] = hydronet.stability(alone, "V", alone_state).verdict
        sim2 = hydronet.Transient(alone, dt=dt, duration=duration, steady_state=alone_state)
        inlet = res.head[row.start]
        sim2.head_schedule("R_UP", inlet.index.to_numpy(), inlet.to_numpy())
        res2 = sim2.run()
        on_branch = _series(res2, alone, "V", "J_IN", "J_OUT")
    report["in_network"] = _extremes(in_network)
    report["on_branch"] = _extremes(on_branch)
    (out / "district.json").write_text(json.dumps(report, indent=2))
    _plot(out / "district.png", in_network, on_branch, valve, trip)
    return report


def _pressure(net, head, node) -> float:
    return float(head[node] - net.nodes.at[node, "elevation"])


def _series(res, net, valve, up, down) -> dict:
    pilot = res.pilot[valve]
    return {"flow_l_per_s": res.flow[valve] * 1000.0,
            "opening_mm": pilot["opening"] * 1000.0,
            "inlet_pressure_m": res.head[up] - net.nodes.at[up, "elevation"],
            "outlet_pressure_m": res.head[down] - net.nodes.at[down, "elevation"]}


def _extremes(series: dict) -> dict:
    return {name: {"min": float(s.min()), "max": float(s.max()), "final": float(s.iloc[-1])}
            for name, s in series.items()}


def _plot(path: Path, net_s: dict, branch_s: dict, valve: str, trip: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [("flow_l_per_s", "valve flow [L/s]"), ("opening_mm", "main-valve opening [mm]"),
             ("outlet_pressure_m", "outlet pressure [m]"),
             ("inlet_pressure_m", "inlet pressure [m]")]
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 10), sharex=True)
    for ax, (key, label) in zip(axes, names, strict=True):
        ax.plot(net_s[key].index, net_s[key], label="in the ky10 network")
        ax.plot(branch_s[key].index, branch_s[key], "--", label="on an isolated branch")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"pilot-operated PRV {valve} of ky10; pump {trip} trips at {T_TRIP} s")
    axes[0].legend()
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="district-out")
    parser.add_argument("--valve", default="~@RV-5")
    parser.add_argument("--trip", default="~@Pump-10")
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--dt", type=float, default=0.005)
    args = parser.parse_args(argv)
    report = run(args.valve, args.trip, args.duration, args.dt, Path(args.out))
    print(json.dumps(report, indent=1))
    print(f"wrote {args.out}/district.json and {args.out}/district.png")


if __name__ == "__main__":
    main()
