"""`Results` of a transient run: pandas tables indexed by time or element id."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hydronet import units as U
from hydronet.elements import pilot_valve as pilot_law
from hydronet.elements import registry
from hydronet.errors import InputError
from hydronet.network.pipe_points import with_points
from hydronet.transient import kernels as K
from hydronet.transient.acceptance import check as acceptance_check
from hydronet.transient.profile import profile
from hydronet.transient.state import WATCH_CHECKS, Recorder, Watch
from hydronet.transient.summary import extremes_line
from hydronet.transient.unit_tables import table_in_units

PILOT_QUANTITIES = list(pilot_law.QUANTITIES)  # the pilot valve's recorded quantities
TABLES = ("head", "flow", "flow_end", "outflow", "pump_speed", "pilot", "envelope",
          "pipe_envelope", "cavity", "surge", "points")  # written by Results.save, in this order


@dataclass
class Recording:
    """What the run recorded (the engine's ``Recorder``) and the ids of its columns."""

    recorder: Recorder
    rows: int  # recorded rows (row 0: the initial state)
    node_ids: list[str]  # columns of Recorder.H, .out, .cav
    pipe_ids: list[str]  # columns of Recorder.Qs, .Qe
    dev_ids: list[str]  # columns of Recorder.Qd, .A
    closed_ids: list[str]  # recorded pipes closed at t = 0 (zero flow, not in the engine)
    surge_nodes: list[str]  # the surge devices' nodes, in Recorder.sd order
    surge_kinds: list[str]  # their models
    watch: Watch | None = None  # the points' tally against the watched limits


@dataclass
class Results:
    """What a run produced.

    Attributes
    ----------
    head : DataFrame       time [s] x recorded node ids, head [m]
    flow : DataFrame       time [s] x recorded link ids, flow [m³/s] (pipes: at their start)
    flow_end : DataFrame   time [s] x recorded pipe ids, flow at the pipe's end [m³/s]
    outflow : DataFrame    time [s] x recorded node ids, demand + leak/burst outflow; a
                           tank's overflow at its maximum level [m³/s]
    pump_speed : DataFrame time [s] x recorded pump and turbine ids, speed ratio N/N_R [-]
                           (a turbine's N_R: its synchronous speed)
    pilot : DataFrame      time [s] x (pilot valve, quantity): opening [m], opening_speed
                           [m/s], pilot_travel [m] (closing travel from fully open),
                           pilot_speed [m/s], control_pressure, pilot_chamber_pressure
                           [Pa gauge], feed_flow, pilot_flow [m³/s]
    envelope : DataFrame   per node: head_max, head_min [m], pressure_max, pressure_min
                           [m of water, gauge] and the time of each (t_head_max, ...);
                           head_initial [m] and pressure_initial, the steady state the
                           run started from. With tanks also (0 at other nodes)
                           overflow [m³], the volume that left a tank at its maximum
                           level, and t_at_max, t_at_min [s], the time it spent at its
                           maximum level and at its minimum (outlet shut or
                           admitting air), and air_admitted [m³], the most air a tank
                           that admits air (sidecar [tanks.<id>]) let into its outlet
    pipe_envelope : DataFrame  per pipe, over all its points: head_max, head_min,
                           pressure_max, pressure_min, and x_* the distance [m] from the
                           pipe's start where each occurred
    stats : dict           dt, n_points, n_steps, wall_s (run phase), setup_s,
                           point_steps_per_s, max_wave_speed_adjustment, ...
    settings : dict        network, duration, dt, start_at (s of the EPANET run the initial
                           state is taken at), events and options of the run
    cavity : DataFrame     with a cavity model: time [s] x recorded node ids, cavity (DVCM)
                           or free-gas (DGCM) volume [m³] at the node; empty without one.
                           The envelopes then also give cavity_max [m³] and t_vapour [s],
                           the time at vapour pressure (DGCM: while the gas volume exceeds
                           ten times its volume at atmospheric pressure); pipe_envelope
                           over each pipe's points, with x_cavity_max and x_t_vapour
    surge : DataFrame      time [s] x (device node, quantity) of the surge devices: flow
                           into the device [m³/s]; tanks: level (surface head) [m]; air
                           vessels: gas_volume [m³] and gas_head (absolute) [m]; relief
                           valves: opening [-]; air valves: air_volume [m³], air_mass [kg]
    points : DataFrame     every grid point of the open pipes (the pipes' points in the
                           engine's order): pipe id (categorical), point (0 at the pipe's
                           start ... N at its end), x [m from the pipe's start], elevation
                           [m, linear between the pipe's end elevations], head_initial [m,
                           the steady head the run started from], head_max, head_min [m]
                           over the run (a pressure [m of water, gauge] is head -
                           elevation); with a cavity model also t_vapour [s] at vapour
                           pressure. The run watches the points against the limits known
                           before it (``Transient.watch_limits``; by default the sidecar's
                           ``[limits]`` and vapour), sampling them every
                           ``settings['watched_limits']['every']`` steps, and adds
                           t_head_max, t_head_min [s] (the times of the
                           sampled extremes) and per watched check (max_pressure,
                           min_pressure, vapour) t_beyond_<check> [s, the samples beyond
                           its limit, each its interval] and t_first_<check> [s, the first
                           sample beyond; -1 never]; the limits are
                           ``settings['watched_limits']``
    network : Network      the network the run was on (not saved); None when the Results
                           were built without one
    events : DataFrame     the controls that fired in the run (``hydronet.transient.
                           controls``: EPANET controls and rules, ``Transient.when``), one
                           row each in order: time [s] (end of the step after which the
                           condition held), control (its name), condition, action (what
                           it did, from when: ``acts_at`` [s], after its delay), source
                           (file and line, or API/CLI); empty when none fired. Saved in
                           ``settings.json`` (``stats['control_events']``). Not the run's
                           inputs: those are ``settings['events']``
    """

    head: pd.DataFrame
    flow: pd.DataFrame
    flow_end: pd.DataFrame
    outflow: pd.DataFrame
    pump_speed: pd.DataFrame
    pilot: pd.DataFrame
    envelope: pd.DataFrame
    pipe_envelope: pd.DataFrame
    stats: dict
    settings: dict = field(default_factory=dict)
    cavity: pd.DataFrame = field(default_factory=pd.DataFrame)
    surge: pd.DataFrame = field(default_factory=pd.DataFrame)
    points: pd.DataFrame = field(default_factory=pd.DataFrame)
    network: object = field(default=None, repr=False, compare=False)
    events: pd.DataFrame = field(default_factory=lambda: events_table([]))

    def __setattr__(self, name, value):
        """A network given to Results (``res.network = net``, as a report of loaded
        results does) gets the run's points inside pipes (``stats['pipe_points']``) as
        nodes, so that checks, profiles and reports find them."""
        if name == "network" and value is not None:
            value = with_points(value, getattr(self, "stats", {}).get("pipe_points"))
        super().__setattr__(name, value)

    @classmethod
    def from_run(cls, sim, model, recording: Recording, stats: dict) -> Results:
        """Turn the kernel arrays of a finished run into tables."""
        net = sim.net
        rec = recording.recorder
        dt = sim.dt
        # rounded so that a time written in a script (1.15) finds its row
        times = pd.Index(np.round(np.arange(recording.rows) * dt * sim.record_every, 9),
                         name="time")
        head = pd.DataFrame(rec.H, index=times, columns=recording.node_ids)
        outflow = pd.DataFrame(rec.out, index=times, columns=recording.node_ids)
        flow = pd.concat([pd.DataFrame(rec.Qs, index=times, columns=recording.pipe_ids),
                          pd.DataFrame(rec.Qd, index=times, columns=recording.dev_ids),
                          pd.DataFrame(0.0, index=times, columns=recording.closed_ids)], axis=1)
        order = [lid for lid in (sim._record_links or net.links) if lid in flow.columns]
        flow = flow[order]
        flow_end = pd.DataFrame(rec.Qe, index=times, columns=recording.pipe_ids)
        lumped = set(getattr(model, "lumped_pipes", ()))
        if lumped:  # a lumped pipe's flow at its end: its last section's
            at = {d: j for j, d in enumerate(recording.dev_ids)}
            ids = [d for d in recording.dev_ids if d in lumped]
            cols = [at[model.device_ids[model.lumped_sections[d][-1]]] for d in ids]
            flow_end = pd.concat([flow_end, pd.DataFrame(rec.Qd[:, cols], index=times,
                                                         columns=ids)], axis=1)
            flow_end = flow_end[[lid for lid in (sim._record_links or net.links)
                                 if lid in flow_end.columns]]
        turbines = getattr(model, "turbines", {})
        pumps = [j for j, d in enumerate(recording.dev_ids)
                 if d in net.pumps.index or d in turbines]
        pump_speed = pd.DataFrame(rec.A[:, pumps], index=times,
                                  columns=[recording.dev_ids[j] for j in pumps])
        pilot = pd.DataFrame(
            rec.pilot.reshape(recording.rows, -1), index=times,
            columns=pd.MultiIndex.from_product([model.pilot_ids, PILOT_QUANTITIES],
                                               names=["valve", "quantity"]))
        for frame in (head, flow, flow_end, outflow, pump_speed):
            frame.columns.name = "id"
        settings = dict(network=net.name,
                        source=str(Path(net.source).resolve()) if net.source else None,
                        duration=sim.duration, dt=dt, record_every=sim.record_every,
                        demand_model=sim.demand_model, friction=sim.friction,
                        cavitation=getattr(sim, "cavitation", None),
                        temperature=getattr(sim, "temperature", None),
                        pump_check_valves=sim.pump_check_valves, events=sim.events,
                        start_at=getattr(sim, "start_at", 0.0),
                        grid=sim.grid.report(), flow_units=_flow_units(net))
        watch = recording.watch
        if watch is not None and watch.every[0] > 0:
            overall, pipes = sim.watched_limits()
            settings["watched_limits"] = dict(overall=overall, pipes=pipes,
                                              every=int(watch.every[0]))
        cavitating = bool(getattr(sim, "cavitation", None))
        cavity = pd.DataFrame(rec.cav, index=times, columns=recording.node_ids) \
            if cavitating else pd.DataFrame(index=times)
        cavity.columns.name = "id"
        envelope = _node_envelope(net, model, dt, sim.steady_state)
        _tank_envelope(net, model, dt, envelope)
        pipe_envelope = _pipe_envelope(net, model)
        if cavitating:
            _cavity_envelopes(net, model, dt, envelope, pipe_envelope)
        points = _point_table(net, model, sim.steady_state, dt, cavitating, recording.watch)
        return cls(head=head, flow=flow, flow_end=flow_end, outflow=outflow,
                   pump_speed=pump_speed, pilot=pilot, envelope=envelope,
                   pipe_envelope=pipe_envelope, stats=stats, settings=settings,
                   cavity=cavity, surge=_surge_table(recording, times), points=points,
                   network=net, events=events_table(stats.get("control_events", [])))

    def to_parquet(self, folder: str | Path) -> Path:
        """Write every recorded table as Parquet and ``settings.json`` to ``folder``
        (see :meth:`save`)."""
        return self.save(folder, "parquet")

    def to_csv(self, folder: str | Path) -> Path:
        """As :meth:`to_parquet`, in CSV."""
        return self.save(folder, "csv")

    def save(self, folder: str | Path, fmt: str = "parquet",
             also: Callable[[Path], list[str]] | None = None) -> Path:
        """Write the tables (``fmt``: 'parquet' or 'csv') and ``settings.json`` to
        ``folder``, whole or not at all.

        Everything is written to a temporary folder beside ``folder``
        (:func:`hydronet.output_folders.staged_folder`) that takes its name only when
        complete, replacing an earlier result there; a failure or an interruption leaves
        the earlier state. Tables without a column (no link recorded, no pump, no pilot
        valve, no cavity model, no surge device) are not written. ``also(tmp)`` may write
        more files (figures) into the temporary folder and return their names.
        ``settings.json`` is written last: ``{"complete": true, "format", "files",
        "settings", "stats"}``. File-system faults raise
        :class:`~hydronet.errors.OutputError` naming the path and the cause.
        """
        # deferred: CLI start-up (output_folders: only commands that write load it)
        from hydronet.output_folders import staged_folder

        if fmt not in ("parquet", "csv"):
            raise InputError(f"Results.save: fmt must be 'parquet' or 'csv', got {fmt!r}")
        with staged_folder(folder) as tmp:
            files = self._write_tables(tmp, fmt)
            if also is not None:
                files += list(also(tmp))
            (tmp / "settings.json").write_text(json.dumps(
                dict(complete=True, format=fmt, files=files, settings=self.settings,
                     stats=self.stats), indent=2, default=_jsonable))
        return Path(folder)

    def _write_tables(self, folder: Path, fmt: str) -> list[str]:
        """Each table with at least one column as ``folder/<name>.<fmt>``; their names."""
        written = []
        for name in TABLES:
            frame: pd.DataFrame = getattr(self, name)
            if frame.shape[1] == 0:
                continue
            frame = frame.copy()
            if isinstance(frame.columns, pd.MultiIndex):
                frame.columns = ["/".join(map(str, c)) for c in frame.columns]
            frame.columns = frame.columns.astype(str)
            path = folder / f"{name}.{fmt}"
            if fmt == "parquet":
                frame.to_parquet(path)
            else:
                frame.to_csv(path)
            written.append(path.name)
        return written

    @classmethod
    def load(cls, folder: str | Path) -> Results:
        """The results :meth:`save` wrote to ``folder`` (Parquet or CSV), with their
        settings and stats; InputError naming the folder when it is not a complete run
        folder."""
        folder = Path(folder)
        meta_path = folder / "settings.json"
        if not folder.is_dir():
            raise InputError(f"{folder}: no such run folder")
        try:
            meta = json.loads(meta_path.read_text())
        except FileNotFoundError:
            raise InputError(f"{folder}: not a hydronet run folder (no settings.json)") \
                from None
        except (OSError, ValueError) as exc:
            raise InputError(f"{meta_path}: unreadable ({exc})") from None
        fmt = meta.get("format") if isinstance(meta, dict) else None
        if not meta.get("complete") or fmt not in ("parquet", "csv"):
            raise InputError(f"{folder}: not a complete run folder of `hydronet surge` "
                             f"(settings.json has no 'complete' and 'format')")
        if not (folder / f"envelope.{fmt}").is_file():
            raise InputError(f"{folder}: not a run folder of a transient (no envelope.{fmt})")
        tables = {name: _read_table(folder / f"{name}.{fmt}", fmt, name) for name in TABLES}
        stats = meta.get("stats", {})
        return cls(**tables, stats=stats, settings=meta.get("settings", {}),
                   events=events_table(stats.get("control_events", [])))

    def vapour_time(self) -> pd.Series:
        """Time [s] each node spent at vapour pressure (needs a cavitation model)."""
        self._need_cavity("vapour_time")
        return self.envelope["t_vapour"]

    def cavity_max(self) -> pd.Series:
        """Largest cavity volume [m³] of each node over the run (needs a cavitation model)."""
        self._need_cavity("cavity_max")
        return self.envelope["cavity_max"]

    def cavitating(self) -> list[str]:
        """Nodes and pipes where a vapour cavity formed, longest time at vapour first."""
        self._need_cavity("cavitating")
        nodes = self.envelope["t_vapour"][self.envelope["t_vapour"] > 0]
        pipes = self.pipe_envelope["t_vapour"][self.pipe_envelope["t_vapour"] > 0]
        return list(pd.concat([nodes, pipes]).sort_values(ascending=False).index)

    def _need_cavity(self, what: str) -> None:
        if "t_vapour" not in self.envelope.columns:
            raise InputError(f"Results.{what}(): the run had no cavitation model; use "
                             f"Transient(..., cavitation='dvcm' or 'dgcm')")

    def most_affected(self, n: int = 5) -> list[str]:
        """The ``n`` nodes with the largest head range (max - min) over the run."""
        span = (self.envelope["head_max"] - self.envelope["head_min"]).sort_values(
            ascending=False)
        return list(span.index[:n])

    # ------------------------------------------------- reports (computed in their modules)
    def units(self, units: str | None = None) -> str:
        """The unit system ``units`` names ('SI' or 'US', any case), by default the one of
        the network's .inp (its flow units: GPM, CFS, MGD, IMGD, AFD mean 'US')."""
        if units is None:
            return U.system_of_flow_units(self.settings.get("flow_units"))
        return U.system(units)

    def table(self, name: str, units: str | None = None) -> pd.DataFrame:
        """A copy of the table ``name`` ('head', 'envelope', 'points' ...) in ``units``
        ('SI' or 'US': ft, psi, gpm, ft/s, ft³; default :meth:`units`); the attributes stay
        SI (:mod:`hydronet.transient.unit_tables`)."""
        return table_in_units(self, name, self.units(units))

    def summary(self, units: str | None = None) -> str:
        """One line: the largest rise and drop of pressure from the initial state at the
        junctions, where and when, and the pressure range, in ``units`` (default
        :meth:`units`)."""
        if self.network is None:
            raise InputError("summary: these Results carry no network (run them with "
                             "Transient)")
        env = self.envelope
        return extremes_line(self.network.nodes["type"], env["head_initial"], env,
                             self.units(units))

    def check(self, max_pressure: float | None = None, min_pressure: float | None = None,
              vapour: bool | None = None, max_velocity: float | None = None,
              per_node: dict | None = None, per_pipe: dict | None = None,
              limits: str | Path | dict | None = None, units: str | None = None):
        """Acceptance of the run against pressure and velocity limits, over every node
        and every interior pipe point (:mod:`hydronet.transient.acceptance`).

        ``max_pressure`` (the pipe rating), ``min_pressure`` (gauge, in m of water or
        psi), ``max_velocity`` (m/s or ft/s), ``vapour`` (default True: reaching the
        vapour pressure is a violation) apply network-wide; ``per_node`` and ``per_pipe``
        ({id: {"max_pressure": ..., ...}}) per element; ``limits`` a limits TOML file (a
        ``[limits]`` table as in the sidecar) or its dict; the sidecar's ``[limits]``
        apply first. Limits given here and the table are in ``units`` (default
        :meth:`units`). Returns an :class:`~hydronet.transient.acceptance.Acceptance`:
        ``.violations`` (a DataFrame: element, kind, check, x where along the pipe,
        extreme, limit, margin, when, duration, unit), ``.table`` (every check, violated
        or not, smallest margin first), ``.passed`` and ``.verdict`` (one line)."""
        return acceptance_check(self, self.units(units), max_pressure=max_pressure,
                                min_pressure=min_pressure, vapour=vapour,
                                max_velocity=max_velocity, per_node=per_node,
                                per_pipe=per_pipe, limits=limits)

    def profile(self, *nodes, path: list | None = None, max_pressure: float | None = None,
                units: str | None = None) -> pd.DataFrame:
        """The run along a path: ``profile(path=[n1, n2, ..., nk])`` (each node joined to
        the next by a link) or ``profile(from_node, to_node)`` (the shortest path by pipe
        length). One row per grid point: distance, node, link, x, elevation,
        head_initial, head_max, head_min, vapour (line), rating (elevation + the maximum
        pressure limit: ``max_pressure`` in ``units`` of pressure, else the sidecar's) —
        in ``units`` (default :meth:`units`); see
        :func:`hydronet.transient.profile.profile`. Its figure:
        :func:`hydronet.report.profile_plot.plot_profile`."""
        if path is not None and nodes:
            raise InputError("profile: give the path (path=[...]) or two nodes, not both")
        if path is None:
            if len(nodes) != 2:
                raise InputError(f"profile: give path=[node, ..., node] or two nodes "
                                 f"(from, to), got {len(nodes)} node(s)")
            path = list(nodes)
        return profile(self, list(path), self.units(units), max_pressure=max_pressure)


BY_ELEMENT = ("envelope", "pipe_envelope")  # tables indexed by element id, not time
TWO_LEVEL = {"pilot": ["valve", "quantity"], "surge": ["node", "quantity"]}


def _read_table(path: Path, fmt: str, name: str) -> pd.DataFrame:
    """One table :meth:`Results.save` wrote (an empty one when it was not written)."""
    if not path.is_file():
        frame = pd.DataFrame(index=pd.Index([], name="id" if name in BY_ELEMENT else "time"))
        return frame
    try:
        if fmt == "parquet":
            frame = pd.read_parquet(path)
        else:
            dtype = {0: str} if name in BY_ELEMENT else {"pipe": str} \
                if name == "points" else None  # ids stay strings ("10", not 10)
            frame = pd.read_csv(path, index_col=0, dtype=dtype)
    except Exception as exc:  # pyarrow and the CSV reader raise many kinds
        raise InputError(f"{path}: unreadable table ({type(exc).__name__}: {exc})") from None
    if name in BY_ELEMENT:
        frame.index = frame.index.astype(str)
        frame.index.name = "id"
    if name in TWO_LEVEL and frame.shape[1]:
        frame.columns = pd.MultiIndex.from_tuples(
            [tuple(str(c).rsplit("/", 1)) for c in frame.columns], names=TWO_LEVEL[name])
    elif name not in BY_ELEMENT and name != "points":
        frame.columns.name = "id"
    return frame


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return str(x)


def _node_envelope(net, model, dt: float, steady) -> pd.DataFrame:
    idx = [model.node_index[n] for n in net.nodes.index]
    z = net.nodes["elevation"].to_numpy()
    hmax, hmin = model.envelopes.h_max[idx], model.envelopes.h_min[idx]
    tmax, tmin = model.envelopes.step_max[idx] * dt, model.envelopes.step_min[idx] * dt
    env = pd.DataFrame(dict(head_max=hmax, head_min=hmin, pressure_max=hmax - z,
                            pressure_min=hmin - z, t_head_max=tmax, t_head_min=tmin,
                            t_pressure_max=tmax, t_pressure_min=tmin), index=net.nodes.index)
    env["head_initial"] = steady.head.reindex(net.nodes.index).to_numpy(dtype=float)
    env["pressure_initial"] = env["head_initial"] - z
    return env


EVENT_COLUMNS = ("time", "control", "condition", "action", "acts_at", "source")


def events_table(rows: list[dict]) -> pd.DataFrame:
    """``Results.events`` of the firing records (dicts with EVENT_COLUMNS)."""
    return pd.DataFrame([{c: r.get(c) for c in EVENT_COLUMNS} for r in rows],
                        columns=list(EVENT_COLUMNS))


def _tank_envelope(net, model, dt: float, env: pd.DataFrame) -> None:
    """Add overflow [m³], t_at_max and t_at_min [s] and air_admitted [m³] (the most air a
    tank admitting air at its bottom held in its outlet) to the node envelope (in place)
    when the network has tanks; 0 at the other nodes (every table's values stay finite)."""
    tank = (net.nodes["type"] == "tank").to_numpy()
    if not tank.any():
        return
    idx = np.array([model.node_index[n] for n in net.nodes.index], dtype=np.int64)
    nodes = model.nodes
    for column, values in (("overflow", nodes.spill[idx]),
                           ("t_at_max", nodes.n_top[idx] * dt),
                           ("t_at_min", nodes.n_bottom[idx] * dt),
                           ("air_admitted", nodes.air_max[idx])):
        env[column] = np.where(tank, values, 0.0)


def tank_limits_note(name: str, env: pd.DataFrame) -> str | None:
    """A message naming the tanks that reached a limit in the run whose node envelope is
    ``env`` (network ``name``), or None."""
    if "t_at_max" not in env.columns:
        return None
    parts = []
    for tid, row in env[(env["t_at_max"] > 0.0) | (env["t_at_min"] > 0.0)].iterrows():
        if row["t_at_max"] > 0.0:
            parts.append(f"tank {tid!r} reached its maximum level at t = "
                         f"{row['t_head_max']:.4g} s and overflowed {row['overflow']:.4g} m³ "
                         f"({row['t_at_max']:.4g} s at its top)")
        if row["t_at_min"] > 0.0 and row.get("air_admitted", 0.0) > 0.0:
            parts.append(f"tank {tid!r} reached its minimum level and admitted air for "
                         f"{row['t_at_min']:.4g} s, at most {row['air_admitted']:.4g} m³ "
                         f"in its outlet")
        elif row["t_at_min"] > 0.0:
            parts.append(f"tank {tid!r} reached its minimum level; its outlet was shut for "
                         f"{row['t_at_min']:.4g} s")
    if not parts:
        return None
    return (f"{name}: {'; '.join(parts)} (Results.envelope: overflow, t_at_max, t_at_min, "
            f"air_admitted)")


def _surge_table(recording: Recording, times: pd.Index) -> pd.DataFrame:
    """The surge devices' recorded quantities (each kind's module names them)."""
    columns = {}
    sd = recording.recorder.sd
    for m, (node, kind) in enumerate(zip(recording.surge_nodes, recording.surge_kinds,
                                         strict=True)):
        for c, name in enumerate(registry.surge_quantities(kind)):
            if name is not None:
                columns[(node, name)] = sd[:, m, c]
    table = pd.DataFrame(columns, index=times)
    if columns:
        table.columns = pd.MultiIndex.from_tuples(table.columns, names=["node", "quantity"])
    return table


def _cavity_envelopes(net, model, dt: float, env: pd.DataFrame, pipe_env: pd.DataFrame
                      ) -> None:
    """Add cavity_max [m³] and t_vapour [s] to the node and pipe envelopes (in place); a
    pipe's over its interior points (0 and its start for a pipe of one segment)."""
    idx = model_indices(model.node_index, net.nodes.index)
    env["cavity_max"] = model.models.nv[idx, K.NV_MAX]
    env["t_vapour"] = model.models.nv_t[idx] * dt
    lumped = list(getattr(model, "lumped_pipes", ()))
    if lumped:  # a lumped pipe's cavities are those of the nodes along it
        full = pipe_env
        pipe_env = full.loc[[p for p in full.index if p in model.pipe_index]].copy()
        for p in lumped:
            chain = model.lumped_nodes[p]
            x = np.arange(len(chain)) * (float(net.pipes.at[p, "length"]) / (len(chain) - 1))
            vol, steps = model.models.nv[chain, K.NV_MAX], model.models.nv_t[chain]
            full.loc[p, "cavity_max"] = vol.max()
            full.loc[p, "x_cavity_max"] = x[int(np.argmax(vol))]
            full.loc[p, "t_vapour"] = steps.max() * dt
            full.loc[p, "x_t_vapour"] = x[int(np.argmax(steps))]
        if len(pipe_env):
            _cavity_envelopes_on_grid(net, model, dt, pipe_env)
            for column in ("cavity_max", "x_cavity_max", "t_vapour", "x_t_vapour"):
                full.loc[pipe_env.index, column] = pipe_env[column]
        return
    _cavity_envelopes_on_grid(net, model, dt, pipe_env)


def _cavity_envelopes_on_grid(net, model, dt: float, pipe_env: pd.DataFrame) -> None:
    """:func:`_cavity_envelopes` of the pipes on the grid (``pipe_env``'s rows)."""
    rows = model_indices(model.pipe_index, pipe_env.index)
    off = model.pipes.off
    k0, k1 = off[rows], off[rows + 1]
    n = k1 - k0 - 1
    length = net.pipes["length"].reindex(pipe_env.index).to_numpy(dtype=float)
    pipe_of, along = _points_of(off)
    interior = (along > 0) & (along < n_of(off)[pipe_of])
    inner = n > 1
    vol = np.where(interior, model.models.pt[K.CV_MAX], -np.inf)
    steps = np.where(interior, model.models.pt_t, np.iinfo(np.int64).min)
    j_vol = _first_max(vol, off)[rows]
    j_steps = _first_max(steps, off)[rows]
    cmax = np.where(inner, model.models.pt[K.CV_MAX, k0 + j_vol], 0.0)
    tv = np.where(inner, model.models.pt_t[k0 + j_steps] * dt, 0.0)
    pipe_env["cavity_max"] = cmax
    pipe_env["x_cavity_max"] = np.where(inner, _position(j_vol, n, length), 0.0)
    pipe_env["t_vapour"] = tv
    pipe_env["x_t_vapour"] = np.where(inner, _position(j_steps, n, length), 0.0)


def model_indices(index_map: dict, ids) -> np.ndarray:
    """Positions [int64] of ``ids`` in a model's id map (node_index, pipe_index)."""
    return np.fromiter((index_map[i] for i in ids), np.int64, count=len(ids))


def n_of(off: np.ndarray) -> np.ndarray:
    """Segments of each pipe from its point offsets."""
    return np.diff(off) - 1


def _points_of(off: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every grid point: its pipe and its index along the pipe (0 at the start)."""
    counts = np.diff(off)
    pipe_of = np.repeat(np.arange(len(counts)), counts)
    return pipe_of, np.arange(int(off[-1])) - off[pipe_of]


def _first_max(values: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Per pipe, the index along it of the first largest of its points' ``values`` (of
    the first NaN if it has one), as numpy's argmax of each pipe's slice gives."""
    if len(off) < 2:
        return np.zeros(0, np.int64)
    pipe_of, along = _points_of(off)
    top = np.maximum.reduceat(values, off[:-1])  # NaN where a pipe has a NaN
    hit = (values == top[pipe_of]) | (np.isnan(values) if values.dtype.kind == "f" else False)
    last = np.iinfo(np.int64).max
    return np.minimum.reduceat(np.where(hit, along, last), off[:-1])


def _position(j: np.ndarray, n: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Distance [m] from the pipe's start of its point ``j`` of ``n`` segments, as
    ``np.linspace(0, length, n + 1)[j]`` gives it (the last point exactly at ``length``)."""
    return np.where(j == n, length, j * (length / n) + 0.0)


def _end_elevations(net, ids) -> tuple[np.ndarray, np.ndarray]:
    """Elevations [m] of the pipes' ends for their pressures: EPANET gives a reservoir only
    a head (wntr stores it as the elevation), so a reservoir end takes the other end's
    elevation (between two reservoirs, the lower head), as the cavity models do."""
    pipes = net.pipes.loc[ids]
    elevation = net.nodes["elevation"].astype(float)
    reservoir = net.nodes["type"] == "reservoir"
    zs = elevation.loc[pipes["start"]].to_numpy()
    ze = elevation.loc[pipes["end"]].to_numpy()
    rs = reservoir.loc[pipes["start"]].to_numpy()
    re_ = reservoir.loc[pipes["end"]].to_numpy()
    low = np.minimum(zs, ze)
    return (np.where(rs & re_, low, np.where(rs, ze, zs)),
            np.where(rs & re_, low, np.where(re_, zs, ze)))


def _pipe_envelope(net, model) -> pd.DataFrame:
    """Per pipe, over all its points: the head and pressure extremes and where [m from
    its start] each occurred (the first such point); a lumped pipe's over its two end
    nodes (``_lumped_envelope``), the pipes in the network's order."""
    env = _grid_pipe_envelope(net, model)
    lumped = list(getattr(model, "lumped_pipes", ()))
    if not lumped:
        return env
    both = pd.concat([env, _lumped_envelope(net, model, lumped)]) if len(env) else \
        _lumped_envelope(net, model, lumped)
    order = [p for p in net.pipes.index if p in both.index]
    return both.loc[order]


def _lumped_envelope(net, model, ids: list[str]) -> pd.DataFrame:
    """The envelope of each lumped pipe (rigid-column sections, ``elements.rigid_column``)
    over the engine nodes along it (its end nodes, a check valve's or inline valve's
    virtual node where it has one, and the nodes between its sections), the first such
    node where each extreme occurred; x [m from its start] k L/M at the k-th of its M + 1
    nodes, pressures with elevations linear between the pipe's end elevations
    (``_end_elevations``)."""
    hmax, hmin = model.envelopes.h_max, model.envelopes.h_min
    zs, ze = _end_elevations(net, ids)
    length = net.pipes["length"].loc[ids].to_numpy(dtype=float)
    rows = []
    for p, z0, z1, L in zip(ids, zs, ze, length, strict=True):
        chain = model.lumped_nodes[p]
        m = len(chain) - 1
        x = np.arange(m + 1) * (L / m)
        x[-1] = L
        z = z0 + (z1 - z0) * x / L
        up, down = hmax[chain], hmin[chain]
        k = [int(np.argmax(up)), int(np.argmin(down)), int(np.argmax(up - z)),
             int(np.argmin(down - z))]
        rows.append((up[k[0]], down[k[1]], up[k[2]] - z[k[2]], down[k[3]] - z[k[3]],
                     x[k[0]], x[k[1]], x[k[2]], x[k[3]]))
    return pd.DataFrame(rows, columns=["head_max", "head_min", "pressure_max",
                                       "pressure_min", "x_head_max", "x_head_min",
                                       "x_pressure_max", "x_pressure_min"],
                        index=pd.Index(ids, name="id"))


def _grid_pipe_envelope(net, model) -> pd.DataFrame:
    """:func:`_pipe_envelope` of the pipes on the grid."""
    ids = model.pipe_ids
    if not len(ids):
        env = pd.DataFrame.from_dict({}, orient="index")
        env.index.name = "id"
        return env
    off = model.pipes.off
    k0 = off[:-1]
    n = n_of(off)
    length = net.pipes["length"].loc[ids].to_numpy(dtype=float)
    _, _, _, zp = point_geometry(net, ids, off)
    hmax, hmin = model.points.h_max, model.points.h_min
    pmax, pmin = hmax - zp, hmin - zp
    j_hmax, j_pmax = _first_max(hmax, off), _first_max(pmax, off)
    j_hmin, j_pmin = _first_max(-hmin, off), _first_max(-pmin, off)
    env = pd.DataFrame(dict(
        head_max=hmax[k0 + j_hmax], head_min=hmin[k0 + j_hmin],
        pressure_max=pmax[k0 + j_pmax], pressure_min=pmin[k0 + j_pmin],
        x_head_max=_position(j_hmax, n, length), x_head_min=_position(j_hmin, n, length),
        x_pressure_max=_position(j_pmax, n, length),
        x_pressure_min=_position(j_pmin, n, length)), index=pd.Index(ids, name="id"))
    return env


def point_geometry(net, ids, off: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For every grid point of the pipes ``ids`` (point offsets ``off``): its pipe (index
    into ``ids``), its index along its pipe, x [m from the pipe's start, as
    ``np.linspace(0, length, n + 1)``] and its elevation [m] (linear between the ends'
    elevations, see :func:`_end_elevations`)."""
    n = n_of(off)
    length = net.pipes["length"].loc[ids].to_numpy(dtype=float)
    zs, ze = _end_elevations(net, ids)
    pipe_of, along = _points_of(off)
    x = np.where(along == n[pipe_of], length[pipe_of], along * (length / n)[pipe_of] + 0.0)
    zp = zs[pipe_of] + (ze - zs)[pipe_of] * x / length[pipe_of]
    return pipe_of, along, x, zp


def _point_table(net, model, steady, dt: float, cavitating: bool, watch: Watch | None
                 ) -> pd.DataFrame:
    """Every grid point (see ``Results.points``) of a run at time step ``dt`` [s]; with a
    cavity model (``cavitating``) its t_vapour, with ``watch`` (the engine's tally of the
    points against the watched limits, ``state.Watch``) its columns. The initial
    head is the steady heads of the pipe's ends, interpolated linearly along it as the
    engine starts it (a check-valve pipe shut at t = 0 stands at its end's head)."""
    ids = list(model.pipe_ids)
    columns = ["pipe", "point", "x", "elevation", "head_initial", "head_max", "head_min"]
    if not ids:
        return pd.DataFrame(columns=columns)
    off = model.pipes.off
    n = n_of(off)
    pipe_of, along, x, zp = point_geometry(net, ids, off)
    pipes = net.pipes.loc[ids]
    hs = steady.head.loc[pipes["start"]].to_numpy(dtype=float)
    he = steady.head.loc[pipes["end"]].to_numpy(dtype=float)
    flow = steady.flow.reindex(ids).to_numpy(dtype=float)
    shut = (pipes["status"] == "cv").to_numpy() & ~(flow > 0.0)
    hs = np.where(shut, he, hs)
    pipe_of, _ = _points_of(off)
    h0 = hs[pipe_of] + (he - hs)[pipe_of] * along / n[pipe_of]
    hmax, hmin = model.points.h_max[: len(along)], model.points.h_min[: len(along)]
    table = pd.DataFrame(dict(
        pipe=pd.Categorical.from_codes(pipe_of, categories=pd.Index(ids, dtype=object)),
        point=along.astype(np.int32), x=x, elevation=zp, head_initial=h0,
        head_max=hmax.copy(), head_min=hmin.copy()))
    if cavitating:
        table["t_vapour"] = model.models.pt_t[: len(along)] * dt
    if watch is not None and watch.every[0] > 0:
        _watch_columns(table, watch, dt)
    return table


NEVER = -1.0  # t_first_<check> of a point never beyond the limit (the tables stay finite)


def _watch_columns(table: pd.DataFrame, watch, step_dt: float) -> None:
    """Add the engine's tally of the points (``state.Watch``) to the point table (in
    place): t_head_max, t_head_min [s] the times of the sampled extremes, and per watched
    check (one that some point has) t_beyond_<check> [s], the time beyond its limit, each
    sample counting its interval of ``Watch.every`` steps (the last one cut at the run's
    end), and t_first_<check> [s] the first sample beyond it (:data:`NEVER`: none). The
    limits themselves are the run's ``settings['watched_limits']``."""
    n = len(table)
    table["t_head_max"] = watch.step_max[:n] * step_dt
    table["t_head_min"] = watch.step_min[:n] * step_dt
    for row, check in enumerate(WATCH_CHECKS):
        if watch.active[row]:
            table[f"t_beyond_{check}"] = watch.beyond[row, :n] * step_dt
            first = watch.first[row, :n]
            table[f"t_first_{check}"] = np.where(first >= 0, first * step_dt, NEVER)


def _flow_units(net) -> str | None:
    """The flow units of the network's .inp (EPANET's ``Units``: GPM, LPS ...), or None."""
    try:
        units = net.wn.options.hydraulic.inpfile_units
    except AttributeError:
        return None
    return str(getattr(units, "name", units)).upper() if units else None
