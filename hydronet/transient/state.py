"""The engine's state: the arrays the compiled time loop reads and writes, by family.

Each family is a module-level ``NamedTuple`` of arrays (struct of arrays: a loop over one
field streams one contiguous array, so the interior update still vectorises). The compiled
kernels take the whole :class:`Engine` (``kernels.advance(step0, n_steps, dt, engine,
err)``) and read named fields; no positional lists of arrays and no string-keyed dicts
pass between modules. ``transient.assemble`` builds the families from the network and its
steady state, ``transient.simulation`` adds the schedules, the surge devices and the
recorder, ``transient.results`` and ``frequency.admittance`` read them back.

Per-kind parameters and state are 2-D rows whose column slots are named in that kind's
module of ``hydronet.elements`` (``pilot_valve`` for ``Pilots.par``/``Pilots.z``, the
surge device modules for ``SurgeDevices.par``/``SurgeDevices.st``). Index arrays are
int64, everything else float64; "point" means a solution point of the MOC grid, "node" an
engine node (the network's nodes, then virtual nodes ``<pipe>#cv`` and ``<pipe>#valve``),
"device" a zero-length link (valve, pump, check valve, pilot valve, turbine) or a short
pipe lumped as a rigid column (``elements.rigid_column``).

Node kinds (``Nodes.type``): ``JUNCTION``, ``RESERVOIR``, ``TANK``, ``INACTIVE`` (no open
link), the codes of ``hydronet.elements.registry`` (re-exported here). A tank's level
stays within [``Nodes.h_lo``, ``Nodes.h_hi``]: at its top its head is held there and the
excess inflow overflows; at its bottom its outlet is shut and the node's head (a
junction's, with no net outflow) may fall below the level, or (``Nodes.admit``) it admits
air: its head is held at ``h_lo`` and ``Nodes.air`` tracks the air let in. Device kinds
(``Devices.type``) are the codes of ``hydronet.elements.registry``.
"""

from __future__ import annotations

from typing import NamedTuple, TypeVar

import numpy as np

from hydronet.elements.registry import INACTIVE, JUNCTION, RESERVOIR, TANK  # noqa: F401


class Pipes(NamedTuple):
    """Per pipe (open pipes, in ``Model.pipe_ids`` order)."""

    off: np.ndarray  # int64 (pipes + 1): index of each pipe's first point; off[-1] = points
    B: np.ndarray  # characteristic impedance a/(g A) [s/m²]
    iB: np.ndarray  # noqa: N815 - 1/B' [m²/s] (B' = B with Brunone's centred term, else B)
    R: np.ndarray  # quadratic friction resistance per segment [s²/m⁵] (h_f = R Q|Q|)
    nu: np.ndarray  # int64: engine node at the pipe's start
    nd: np.ndarray  # int64: engine node at the pipe's end
    CM: np.ndarray  # this step's C- constant at the start, Q = CM + H/B [m³/s]
    CP: np.ndarray  # this step's C+ constant at the end, Q = CP - H/B [m³/s]
    chunks: np.ndarray  # int64: first pipe of each chunk of the parallel interior update,
    #                     then the number of pipes; empty: one thread (transient.parallel)


class Points(NamedTuple):
    """Per solution point (all pipes' points end to end)."""

    H: np.ndarray  # head [m] (current step; swapped with Hn inside a block)
    Q: np.ndarray  # flow [m³/s] (with a cavity model: the downstream-side flow)
    Hn: np.ndarray  # scratch for the next step's heads [m]
    Qn: np.ndarray  # scratch for the next step's flows [m³/s] (Brunone: last step's)
    h_max: np.ndarray  # largest head so far [m]
    h_min: np.ndarray  # smallest head so far [m]


class Nodes(NamedTuple):
    """Per engine node."""

    type: np.ndarray  # int64: JUNCTION, RESERVOIR, TANK, INACTIVE
    S: np.ndarray  # sum of 1/B of the pipe ends at the node [m²/s]
    z: np.ndarray  # elevation [m]
    qd: np.ndarray  # fixed demand now [m³/s]
    qd_sched: np.ndarray  # int64: schedule of the fixed demand, -1 none
    ko: np.ndarray  # orifice coefficient now (emitter, orifice demand, burst) [m³/s/√m]
    ko0: np.ndarray  # its value at t = 0 [m³/s/√m]
    ko_sched: np.ndarray  # int64: schedule of its change from ko0, -1 none
    Hres: np.ndarray  # reservoir head now [m]
    Hres_sched: np.ndarray  # int64: schedule of the reservoir head, -1 none
    area: np.ndarray  # tank plan area [m²]
    h_lo: np.ndarray  # tank: lowest level as head, elevation + minimum level [m] (-inf none)
    h_hi: np.ndarray  # tank: highest level as head, elevation + maximum level [m] (inf none)
    lim: np.ndarray  # int64: tank at a limit this step: 1 at its top (overflowing), -1 at its
    #                  bottom (outlet shut: the node is a junction, its level held), -2 at its
    #                  bottom admitting air (head held at h_lo, air replaces what leaves), 0
    #                  neither
    spill: np.ndarray  # tank: volume overflowed so far [m³]
    n_top: np.ndarray  # int64: tank: steps it spent at its top
    n_bottom: np.ndarray  # int64: tank: steps it spent at its bottom
    admit: np.ndarray  # int64: tank: 1 if it admits air at its bottom (sidecar), else 0
    air: np.ndarray  # tank: volume of air admitted into its outlet now [m³] (0 none)
    air_new: np.ndarray  # tank: that volume at the end of the step being solved [m³]
    air_max: np.ndarray  # tank: the largest volume of air admitted so far [m³]
    cluster: np.ndarray  # int64: device cluster of the node, -1 joined by pipes only
    H: np.ndarray  # head [m]
    Cn: np.ndarray  # this step's sum of the pipe ends' C constants [m³/s]
    out: np.ndarray  # demand + orifice outflow; a tank's overflow [m³/s]
    qx: np.ndarray  # side flow out of the node from dynamic devices this step [m³/s]
    cap: np.ndarray  # storage of the lumped pipes' compliance at the node, Σ g A L/(2 a²)
    #                  [m²] (junctions; a tank's is in its area), 0 elsewhere
    h_start: np.ndarray  # a node with cap: its head at the step's start [m]
    h_back: np.ndarray  # a node with cap: its head at the previous step's start [m] (BDF2)


class Envelopes(NamedTuple):
    """Per engine node: the extremes of its head over the run."""

    h_max: np.ndarray  # largest head [m]
    h_min: np.ndarray  # smallest head [m]
    step_max: np.ndarray  # int64: step at which h_max occurred
    step_min: np.ndarray  # int64: step at which h_min occurred


class Devices(NamedTuple):
    """Per device (zero-length link; ``Model.device_ids`` order)."""

    type: np.ndarray  # int64: kind code (elements.registry)
    nu: np.ndarray  # int64: engine node upstream
    nd: np.ndarray  # int64: engine node downstream
    lu: np.ndarray  # int64: index of nu within its cluster
    ld: np.ndarray  # int64: index of nd within its cluster
    kfull: np.ndarray  # loss at full opening, k(τ) = kfull/τ² + koff [s²/m⁵]
    koff: np.ndarray  # offset of the loss law [s²/m⁵]
    tau0: np.ndarray  # opening at t = 0 [-]
    tau_sched: np.ndarray  # int64: schedule of the opening τ(t), -1 none
    tau: np.ndarray  # opening now [-] (a turbine's wicket gate; valves keep it in k)
    k: np.ndarray  # loss now (inf: shut) [s²/m⁵]
    cv: np.ndarray  # int64: 1 if it has a check valve (check valves, pumps)
    cvs: np.ndarray  # int64: its check valve's state, 1 open, 0 shut
    ctime: np.ndarray  # check valve: the disc's closing time [s] (0: instantaneous)
    cstart: np.ndarray  # check valve: the time its disc started to close [s] (inf: none)
    Q: np.ndarray  # flow [m³/s]
    QR: np.ndarray  # pump, turbine: rated flow [m³/s]
    HR: np.ndarray  # pump, turbine: rated head [m]
    alpha: np.ndarray  # pump, turbine: speed ratio N/N_R [-]
    beta: np.ndarray  # pump, turbine: torque ratio T/T_R [-] (tripped pumps, turbines)
    alpha_set: np.ndarray  # pump: speed it is driven at; turbine: synchronous speed [-]
    speed_sched: np.ndarray  # int64: pump speed schedule, -1 none
    trip_t: np.ndarray  # pump: trip time; turbine: load rejection time [s] (inf: never)
    tripped: np.ndarray  # int64: pump: 1 once tripped; turbine: 1 once its load is off
    kspeed: np.ndarray  # pump, turbine: T_R/(I ω_R) [1/s]
    tab: np.ndarray  # int64: pump: offset of its Suter tables in suter_wh/suter_wb
    suter_wh: np.ndarray  # Suter head tables of all pumps, end to end [-]
    suter_wb: np.ndarray  # Suter torque tables of all pumps, end to end [-]
    pilot: np.ndarray  # int64: pilot valve: its row in Pilots, -1 other kinds
    chart: np.ndarray  # hill charts of all turbines end to end (elements.turbine.pack);
    #                    a turbine's offset in it is its ``tab``
    inert: np.ndarray  # rigid column (a lumped pipe): inertance L/(g A) [s²/m²], else 0
    q_prev: np.ndarray  # rigid column: its flow at the step's start [m³/s]
    q_prev2: np.ndarray  # rigid column: its flow a step earlier [m³/s] (BDF2)


class Pilots(NamedTuple):
    """Per pilot-operated valve (rows; slots named in ``elements.pilot_valve``)."""

    par: np.ndarray  # (valves, pilot_valve.N_PARAMS) parameters, SI
    z: np.ndarray  # (valves, pilot_valve.N_STATE) internal state
    side: np.ndarray  # (valves, 2) feed flow into the valve at its inlet, pilot flow out
    #                   at its outlet [m³/s], this step


class Clusters(NamedTuple):
    """Nodes joined by devices, solved together (CSR lists)."""

    noff: np.ndarray  # int64 (clusters + 1): offsets into nodes
    nodes: np.ndarray  # int64: engine nodes of each cluster
    doff: np.ndarray  # int64 (clusters + 1): offsets into devs
    devs: np.ndarray  # int64: devices of each cluster
    coff: np.ndarray  # int64 (clusters + 1): offsets into chain (pairs) of each cluster's
    #                   lumped pipes
    chain: np.ndarray  # int64 (2 per lumped pipe): its first section's position in its
    #                    cluster's devs, its number of sections (``elements.rigid_column``)
    size: int  # largest number of unknowns of a cluster (nodes + 2 devices)
    solved: int  # largest linear system of a cluster's Newton iteration: its unknowns less
    #              the lumped pipes' inner heads and flows (eliminated along each chain)
    #              and the speeds of devices that have none


class Schedules(NamedTuple):
    """Piecewise-linear tables of time-dependent inputs (CSR)."""

    off: np.ndarray  # int64 (tables + 1): offsets into t and v
    t: np.ndarray  # times [s]
    v: np.ndarray  # values (unit of the input the table drives)


class Models(NamedTuple):
    """The unsteady friction and cavity models (packed rows; see transient.kernels)."""

    mode: np.ndarray  # int64[2]: friction model, cavity model
    par: np.ndarray  # float64[1]: ψ, the weight of the new cavity growth rate
    uf: np.ndarray  # (pipes, 3): Brunone's k; weighting gain [s/m²]; laminar resistance
    w_e: np.ndarray  # (pipes, J): recursive decay of each weighting term
    w_g: np.ndarray  # (pipes, J): gain of each weighting term
    w_y: np.ndarray  # (J+1, points): weighting terms' state [m³/s] and their sum
    w_yu: np.ndarray  # (J+1, points): the same of a cavitating point's upstream flow
    pt: np.ndarray  # (8, points): cavity quantities by point (kernels.CV_*)
    pt_t: np.ndarray  # int64 (points): steps each point spent at vapour
    nv: np.ndarray  # (nodes, 7): cavity quantities by node (kernels.NV_*)
    nv_t: np.ndarray  # int64 (nodes): steps each node spent at vapour
    vapour_gauge_head: float  # vapour pressure as gauge head [m]


class SurgeDevices(NamedTuple):
    """Surge-protection devices at nodes (rows; slots named in each kind's module)."""

    at_node: np.ndarray  # int64 (nodes): the device at each node, -1 none
    kind: np.ndarray  # int64: kind code (elements.registry.SURGE_KINDS)
    node: np.ndarray  # int64: its engine node
    par: np.ndarray  # (devices, surge.N_PAR) parameters
    st: np.ndarray  # (devices, surge.N_STATE) state


class Recorder(NamedTuple):
    """What is recorded every ``every`` steps (row 0: the initial state)."""

    every: int  # steps between records
    nodes: np.ndarray  # int64: recorded engine nodes
    pipes: np.ndarray  # int64: recorded pipes
    devs: np.ndarray  # int64: recorded devices
    H: np.ndarray  # (rows, nodes) head [m]
    out: np.ndarray  # (rows, nodes) demand + orifice outflow; tanks' overflow [m³/s]
    Qs: np.ndarray  # (rows, pipes) flow at the pipe's start [m³/s]
    Qe: np.ndarray  # (rows, pipes) flow at the pipe's end [m³/s]
    Qd: np.ndarray  # (rows, devs) device flow [m³/s] (pilot valve: main + feed flow)
    A: np.ndarray  # (rows, devs) speed ratio [-] (pumps)
    pilot: np.ndarray  # (rows, pilot valves, 8) pilot valve state and side flows
    cav: np.ndarray  # (rows, nodes) cavity or free-gas volume [m³] (cavity model only)
    sd: np.ndarray  # (rows, surge devices, 3) the devices' recorded quantities


WATCH_CHECKS = ("max_pressure", "min_pressure", "vapour")  # Watch's rows, in order


class Watch(NamedTuple):
    """Per solution point, the acceptance limits known before the run and how the point's
    head stood against them, sampled every ``every[0]`` steps (0: not watched; then the
    per-point arrays are empty). Its rows are :data:`WATCH_CHECKS`: the upper limit (the
    pipe rating), the minimum service pressure, the vapour pressure, all as heads
    (elevation + pressure); ±inf where a point has no such limit. A sample at step s
    counts for the interval (s, s + every], cut at the run's end: the node recordings'
    rule."""

    every: np.ndarray  # int64 (2): steps between samples (0 off), steps of the whole run
    active: np.ndarray  # int64 (3): 1 where some point has that row's limit
    limit: np.ndarray  # (3, points) limit heads [m]: upper, lower, vapour
    beyond: np.ndarray  # int64 (3, points) steps beyond each limit (its samples' intervals)
    first: np.ndarray  # int64 (3, points) step of the first sample beyond, -1 none
    h_max: np.ndarray  # (points) largest sampled head [m]
    h_min: np.ndarray  # (points) smallest sampled head [m]
    step_max: np.ndarray  # int64 (points) step of h_max
    step_min: np.ndarray  # int64 (points) step of h_min


def no_watch() -> Watch:
    """A run whose points are not watched."""
    return Watch(every=np.zeros(2, np.int64), active=np.zeros(3, np.int64),
                 limit=np.zeros((3, 0)),
                 beyond=np.zeros((3, 0), np.int64), first=np.zeros((3, 0), np.int64),
                 h_max=np.zeros(0), h_min=np.zeros(0), step_max=np.zeros(0, np.int64),
                 step_min=np.zeros(0, np.int64))


def watch(limit: np.ndarray, heads: np.ndarray, every: int, n_steps: int) -> Watch:
    """Watch the points against ``limit`` ((3, points) heads [m]), starting from their
    initial ``heads`` [m], sampled every ``every`` steps of a run of ``n_steps``."""
    n = heads.shape[0]
    # np.full, not np.zeros: the compiled tally updates these counters with masked vector
    # loads and stores, which never fault a page in. On pages that calloc left unmapped,
    # every masked access then takes a microcode assist: a 60 s run of one pipe took
    # 2.5-3 s instead of 0.6 s whenever its arrays landed on fresh pages.
    return Watch(every=np.array([int(every), int(n_steps)], np.int64),
                 active=np.isfinite(limit).any(axis=1).astype(np.int64),
                 limit=np.ascontiguousarray(limit),
                 beyond=np.full((3, n), 0, np.int64), first=np.full((3, n), -1, np.int64),
                 h_max=heads.copy(), h_min=heads.copy(), step_max=np.full(n, 0, np.int64),
                 step_min=np.full(n, 0, np.int64))


class Triggers(NamedTuple):
    """Armed controls the compiled loop checks after every step (``transient.controls``).

    A trigger holds when its node's head crosses ``value`` (``HEAD_BELOW``, ``HEAD_ABOVE``:
    a pressure or tank-level threshold turned into a head, elevation + threshold [m]) or
    when the time reaches ``value`` (``AT_TIME`` [s]); the loop stops at the first step
    after which an armed trigger holds, and the run loop applies its action."""

    kind: np.ndarray  # int64: controls.HEAD_BELOW, HEAD_ABOVE, AT_TIME
    node: np.ndarray  # int64: engine node whose head is watched (AT_TIME: unused, 0)
    value: np.ndarray  # threshold head [m] (AT_TIME: time [s])
    armed: np.ndarray  # int64: 1 while it may fire, 0 once fired or never armed


class Engine(NamedTuple):
    """Everything one call of ``kernels.advance`` reads and writes."""

    pipes: Pipes
    points: Points
    nodes: Nodes
    envelopes: Envelopes
    devices: Devices
    pilots: Pilots
    clusters: Clusters
    schedules: Schedules
    models: Models
    surge: SurgeDevices
    recorder: Recorder
    watch: Watch
    triggers: Triggers


def no_triggers() -> Triggers:
    """A run without controls (empty rows: the loop's check costs one comparison a step)."""
    return Triggers(kind=np.zeros(0, np.int64), node=np.zeros(0, np.int64),
                    value=np.zeros(0), armed=np.zeros(0, np.int64))


def no_surge_devices(n_nodes: int, n_par: int, n_state: int) -> SurgeDevices:
    """A network without surge devices (empty rows)."""
    return SurgeDevices(at_node=np.full(n_nodes, -1, np.int64), kind=np.zeros(0, np.int64),
                        node=np.zeros(0, np.int64), par=np.zeros((0, n_par)),
                        st=np.zeros((0, n_state)))


# ---------------------------------------------------------------- one type per field
# numba compiles ``kernels.advance`` anew (a minute or more of CPU: everything is inlined
# into it) for every distinct type of its Engine; a field's dtype, layout, number of
# dimensions and writeability are all part of that type. The engine's tables are therefore
# built through :func:`fixed`, which gives every field one type whatever built it: int64
# for the fields below, float64 for the others, C-contiguous and writeable.
INTEGER_FIELDS: dict[str, frozenset[str]] = {
    "Pipes": frozenset({"off", "nu", "nd", "chunks"}),
    "Nodes": frozenset({"type", "qd_sched", "ko_sched", "Hres_sched", "lim", "n_top",
                        "n_bottom", "admit", "cluster"}),
    "Envelopes": frozenset({"step_max", "step_min"}),
    "Devices": frozenset({"type", "nu", "nd", "lu", "ld", "tau_sched", "cv", "cvs",
                          "speed_sched", "tripped", "tab", "pilot"}),
    "Clusters": frozenset({"noff", "nodes", "doff", "devs", "coff", "chain"}),
    "Models": frozenset({"mode", "pt_t", "nv_t"}),
    "SurgeDevices": frozenset({"at_node", "kind", "node"}),
    "Recorder": frozenset({"nodes", "pipes", "devs"}),
    "Watch": frozenset({"every", "active", "beyond", "first", "step_max", "step_min"}),
    "Triggers": frozenset({"kind", "node", "armed"}),
    "Schedules": frozenset({"off"}),
}
SCALAR_FIELDS: dict[str, dict[str, type]] = {  # fields that are numbers, not arrays
    "Clusters": {"size": int, "solved": int},
    "Models": {"vapour_gauge_head": float},
    "Recorder": {"every": int},
}
DIMENSIONS: dict[str, dict[str, int]] = {  # arrays of more than one dimension
    "Pilots": {"par": 2, "z": 2, "side": 2},
    "Models": {"uf": 2, "w_e": 2, "w_g": 2, "w_y": 2, "w_yu": 2, "pt": 2, "nv": 2},
    "SurgeDevices": {"par": 2, "st": 2},
    "Recorder": {"H": 2, "out": 2, "Qs": 2, "Qe": 2, "Qd": 2, "A": 2, "pilot": 3, "cav": 2,
                 "sd": 3},
    "Watch": {"limit": 2, "beyond": 2, "first": 2},
}
FAMILIES = (Pipes, Points, Nodes, Envelopes, Devices, Pilots, Clusters, Schedules, Models,
            SurgeDevices, Recorder, Watch, Triggers)
Family = TypeVar("Family", Pipes, Points, Nodes, Envelopes, Devices, Pilots, Clusters,
                 Schedules, Models, SurgeDevices, Recorder, Watch, Triggers)


def fixed(family: Family) -> Family:
    """``family`` with every field of its one type: arrays int64 (:data:`INTEGER_FIELDS`)
    or float64, C-contiguous, writeable, of the number of dimensions of
    :data:`DIMENSIONS` (1 if not listed); numbers int or float (:data:`SCALAR_FIELDS`).
    An array already so is kept as it is (the same object: no copy), so the tables the
    run's Model holds stay the ones the kernels write into. Raises TypeError naming the
    field if an array has another number of dimensions, or an integer field holds floats
    (a bug where it was built)."""
    name = type(family).__name__
    integers = INTEGER_FIELDS.get(name, frozenset())
    scalars = SCALAR_FIELDS.get(name, {})
    dims = DIMENSIONS.get(name, {})
    values = {}
    for field, value in zip(family._fields, family, strict=True):
        if field in scalars:
            values[field] = scalars[field](value)
            continue
        if field in integers and np.asarray(value).dtype.kind not in "biu":
            raise TypeError(f"{name}.{field}: {np.asarray(value).dtype} array, expected "
                            f"integers")
        array = np.require(value, np.int64 if field in integers else np.float64, ["C", "W"])
        if array.ndim != dims.get(field, 1):
            raise TypeError(f"{name}.{field}: {array.ndim}-D array, expected "
                            f"{dims.get(field, 1)}-D")
        values[field] = array
    return type(family)(**values)


def engine(**families) -> Engine:
    """The :class:`Engine` of the given families (keyword per field), each :func:`fixed`:
    every run of every network hands the compiled kernels the same types."""
    return Engine(**{name: fixed(family) for name, family in families.items()})


def _check_field_tables() -> None:
    """The tables above name only fields that exist (checked at import)."""
    by_name = {f.__name__: f for f in FAMILIES}
    for table in (INTEGER_FIELDS, SCALAR_FIELDS, DIMENSIONS):
        for name, fields in table.items():
            unknown = set(fields) - set(by_name[name]._fields)
            if unknown:
                raise AssertionError(f"transient.state: {name} has no field {sorted(unknown)}")


_check_field_tables()
