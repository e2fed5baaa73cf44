"""A valve-design study read from TOML and validated; every error names the file and key.

::

    name = "regulating-line"
    seed = 1
    network = "../networks/regulating_line.inp"   # relative to this file, or a bundled name
    card = "pilot-fcv-dn50"                       # the catalogue card being designed
    setpoint_t_per_h = 30.0                       # the flow the valve should hold (needed
                                                  # by the *_t_per_h objectives only)

    [locations]                 # exactly one of:
    links = ["V_PILOT"]         #   these links
    # valve_types = ["PRV", "FCV"]   every EPANET valve of these types
    # tagged = "pilot-fcv-dn50"      every link the network tags with this card

    [variables.K1_N_per_mm]     # name = the column in the outputs, in the unit below
    key = "main_spring_stiffness_N_per_m"   # the card key it sets (SI)
    low = 11.2
    high = 13.2
    unit = "N/mm"

    [[scenarios]]
    name = "step"
    kind = "transient"                       # or "steady" (stable flow only)
    reservoir_pressure_MPa = { R_IN = 0.7 }  # initial reservoir heads: p / (rho g) above z = 0
    duration_s = 2.0
    dt_s = 0.001
    events = [{ kind = "reservoir_step", node = "R_IN", at_s = 0.2, to_MPa = 1.6 }]

    [objectives]
    names = ["response_time_s", "peak_flow_t_per_h", "flow_error_t_per_h"]
    # or pressure objectives of the valve's outlet (its EPANET end node), for a pressure-
    # reducing valve: names = ["outlet_pressure_error_m", "outlet_response_time_s"]

    [constraints]
    pipe_rating_MPa = 2.5            # the largest pressure anywhere must stay below this
    vapour_pressure_head_m = -10.1   # the smallest gauge pressure head must stay above this

    [doe]
    samples = 50
    [surrogate]
    name = "ltiwoa-bp"               # the paper's; or bp, gp, mlp (hydronet.optimise.plugins)
    [optimiser]
    name = "imocoa"                  # the paper's; or nsga2
    population = 40
    generations = 60
    [verification]
    front_points = 8     # front members re-simulated per round (schemes A, B, C, knee first)
    tolerance = 0.05     # stop when the surrogate's error on the front is below this
    max_rounds = 3       # infill rounds (the budget)
    choose = "knee"      # the scheme written to per_node.csv: A, B, C or knee
    [execution]
    retries = 1

Reservoir and other scenario keys: ``reservoir_head_m = {id = m}``, ``head_offset_m``
(added to every reservoir: a network pressure level), ``t_step_s`` (the step the response
is measured from; default the first event), ``band`` (settling band, 0.05) and ``tail_s``
(the window of the stable value, 0.5 s), ``start_at`` (the scenario starts from the
.inp's extended-period state at this time of its run: "HH:MM", "HH:MM:SS" or seconds;
steady scenarios too; default the snapshot at 0:00), ``friction`` (a ``Transient`` friction model,
default "quasi-steady") and ``cavitation`` ("dvcm" or "dgcm"; default none: then
pressures below vapour are not physical and a vapour constraint judges them).
Events: every event of the Python API, by its ``Transient`` method's name, with the keys
of :mod:`hydronet.transient.event_kinds` (the unit in each key's suffix): ``close_valve``/
``open_valve`` (``link``, ``start_s``, ``duration_s``, ``final``, ``law``, ``exponent``),
``trip_pump`` (``pump``, ``at_s``), ``pump_speed`` (``pump``, ``times_s``, ``speeds``),
``head_schedule`` (``node``, ``times_s``, ``heads_m``), ``demand_schedule`` (``node``,
``times_s``, ``demands_m3s``), ``burst`` (``node``, ``start_s``, ``duration_s``,
``coeff_m3s_per_sqrt_m``), ``reservoir_step`` (``node``, ``at_s`` and one of ``to_MPa``,
``to_head_m``, ``delta_m``), ``demand_step`` (``nodes`` = list or ``"all"``, ``at_s``,
``factor``).

Objectives (:data:`OBJECTIVES`, all minimised, each the worst case over the scenarios):
the flow ones are figures of the valve's flow [t/h]; the ``outlet_*`` ones of the gauge
pressure head [m] (head - elevation) at the valve's outlet, the EPANET link's end node.
``outlet_pressure_error_m`` is measured against the link's EPANET PRV setting, so every
location must be an EPANET PRV: :func:`hydronet.optimise.problem.resolve_locations` raises
InputError otherwise (before anything is simulated). ``setpoint_t_per_h`` may be left out
when no ``*_t_per_h`` objective is asked for. The response times, peaks and overshoot need
a transient scenario.

Everything is checked at load, before the first simulation: an unknown table or key
(with a close match: "did you mean `samples`?"), a value of the wrong type or range, a
surrogate or optimiser name or option its class does not take (the class is built once
here), a location, scenario reservoir or event node that is not an element of the right
kind in the network. Integer sizes are bounded (``samples`` <= 100,000, a transient
scenario <= 10 million steps).
"""

from __future__ import annotations

import hashlib
import importlib.resources
import inspect
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from hydronet.elements.valve_family import SCHEMA
from hydronet.errors import InputError
from hydronet.network import load
from hydronet.network.at_time import parse_time
from hydronet.network.catalogue import catalogue
from hydronet.network.toml_file import did_you_mean, read_toml
from hydronet.optimise import plugins
from hydronet.transient.assemble import CAVITATION_MODELS, FRICTION_MODELS
from hydronet.transient.event_kinds import element_ids, event_start, parse_event
from hydronet.units import mpa_to_head

UNITS = {"N/mm": 1e3, "N/m": 1.0, "mm": 1e-3, "m": 1.0, "kg": 1.0, "g": 1e-3, "MPa": 1e6,
         "kPa": 1e3, "Pa": 1.0, "s": 1.0, "ms": 1e-3, "N*s/m": 1.0, "-": 1.0}
OBJECTIVES = {  # name -> what it is (all minimised)
    "response_time_s": "worst response time over the transient scenarios",
    "peak_flow_t_per_h": "largest peak flow over the transient scenarios",
    "overshoot_percent": "largest (peak - stable) / stable over the transient scenarios",
    "flow_error_t_per_h": "worst |stable flow - setpoint| over all scenarios",
    "outlet_pressure_error_m": "worst |stable outlet gauge pressure - the PRV's EPANET setting| "
                               "over all scenarios",
    "outlet_pressure_peak_m": "largest outlet gauge pressure over the transient scenarios",
    "outlet_response_time_s": "worst response time of the outlet pressure over the transient "
                              "scenarios",
}
DYNAMIC_OBJECTIVES = ("response_time_s", "peak_flow_t_per_h", "overshoot_percent",
                      "outlet_pressure_peak_m", "outlet_response_time_s")  # need a transient
SCHEME_OBJECTIVE = {"A": "response_time_s", "B": "peak_flow_t_per_h",
                    "C": "flow_error_t_per_h"}
TOP_KEYS = {"name", "seed", "network", "wave_speed_m_per_s", "card", "card_overrides",
            "setpoint_t_per_h", "locations", "variables", "scenarios", "objectives",
            "constraints", "doe", "surrogate", "optimiser", "verification", "execution"}
SECTION_KEYS = {  # the fixed keys of each table ([surrogate] and [optimiser] also pass
    # their other keys to the chosen class, which is built at load time to check them)
    "objectives": {"names"},
    "constraints": {"pipe_rating_MPa", "vapour_pressure_head_m"},
    "doe": {"samples"},
    "verification": {"front_points", "tolerance", "max_rounds", "choose"},
    "execution": {"retries"},
}
STEADY_KEYS = {"name", "kind", "reservoir_pressure_MPa", "reservoir_head_m", "head_offset_m",
               "start_at"}
MAX_SAMPLES = 100_000  # DOE designs
MAX_STEPS = 10_000_000  # time steps of one transient scenario (duration_s / dt_s)


@dataclass(frozen=True)
class Variable:
    """A design variable: ``name`` in ``unit`` between ``low`` and ``high``; sets card key
    ``key`` to value·``factor`` (SI)."""

    name: str
    key: str
    low: float
    high: float
    unit: str
    factor: float


@dataclass
class Scenario:
    """One operating case simulated for every design (see the module docstring)."""

    name: str
    kind: str
    reservoir_heads: dict[str, float]  # reservoir id -> head [m]
    head_offset_m: float = 0.0
    duration_s: float = 0.0
    dt_s: float | None = None
    events: list[dict] = field(default_factory=list)
    t_step_s: float = 0.0
    band: float = 0.05
    tail_s: float = 0.5
    friction: str = "quasi-steady"
    cavitation: str | None = None
    start_at: float | None = None  # s of the EPANET run the state is taken at (None: 0)

    def as_dict(self) -> dict:
        """Plain data (hashed into each evaluation's key, sent to workers); ``start_at``
        only when given, so that the keys of studies without it stay as they were."""
        out = dict(name=self.name, kind=self.kind, reservoir_heads=self.reservoir_heads,
                   head_offset_m=self.head_offset_m, duration_s=self.duration_s,
                   dt_s=self.dt_s, events=self.events, t_step_s=self.t_step_s,
                   band=self.band, tail_s=self.tail_s, friction=self.friction,
                   cavitation=self.cavitation)
        if self.start_at is not None:
            out["start_at"] = self.start_at
        return out


@dataclass
class Study:
    """A validated study. ``locations`` is resolved against the network by
    :func:`hydronet.optimise.problem.resolve_locations`."""

    path: Path
    name: str
    seed: int
    network: Path
    network_sha: str
    wave_speed: float
    card: str
    card_overrides: dict
    setpoint_t_per_h: float | None  # t/h; None when no flow objective needs it
    locations: dict
    variables: list[Variable]
    scenarios: list[Scenario]
    objectives: list[str]
    pipe_rating_mpa: float | None
    vapour_pressure_head_m: float | None
    samples: int = 50
    surrogate: dict = field(default_factory=lambda: {"name": "ltiwoa-bp"})
    optimiser: dict = field(default_factory=lambda: {"name": "imocoa"})
    front_points: int = 8
    tolerance: float = 0.05
    max_rounds: int = 3
    choose: str = "knee"
    retries: int = 1

    @property
    def bounds(self) -> dict[str, tuple[float, float]]:
        """Variable name -> (low, high) in the variable's unit."""
        return {v.name: (v.low, v.high) for v in self.variables}

    @property
    def constraints(self) -> list[str]:
        """Names of the constraint values (each must be <= 0)."""
        out = []
        if self.pipe_rating_mpa is not None:
            out.append("surge_margin_m")
        if self.vapour_pressure_head_m is not None:
            out.append("vapour_margin_m")
        return out

    def to_si(self, design: dict) -> dict[str, float]:
        """Card overrides (SI keys) of a design given in the variables' units."""
        return {v.key: float(design[v.name]) * v.factor for v in self.variables}


def load_study(path: str | Path) -> Study:
    """Read and validate a study TOML file."""
    path = Path(path)
    data = read_toml(path, "study")
    r = _Reader(path)
    r.keys(data, TOP_KEYS)
    for table, allowed in SECTION_KEYS.items():
        r.keys(r.table(data, table), allowed, f"{table}.")
    if "name" in data:
        r.string(data, "name")
    network = _network_path(r, r.string(data, "network"))
    card_id = r.string(data, "card")
    card = _card(r, card_id)
    overrides = data.get("card_overrides", {})
    if not isinstance(overrides, dict):
        r.fail("card_overrides", "must be a table of card keys")
    try:
        card.with_overrides(overrides, f"{path} [card_overrides]")
    except InputError as exc:
        raise InputError(str(exc)) from None
    verification = r.table(data, "verification")
    study = Study(
        path=path, name=str(data.get("name", path.stem)),
        seed=r.integer(data, "seed", 0, 0, high=2**32 - 1), network=network,
        network_sha=hashlib.sha256(network.read_bytes()).hexdigest()[:16],
        wave_speed=r.number(data, "wave_speed_m_per_s", 1200.0, 1.0, 1e4),
        card=card_id, card_overrides=overrides,
        setpoint_t_per_h=r.number(data, "setpoint_t_per_h", math.nan, 0.0, 1e7),
        locations=_locations(r, data),
        variables=_variables(r, data, card),
        scenarios=_scenarios(r, data),
        objectives=_objectives(r, data),
        pipe_rating_mpa=r.number(r.table(data, "constraints"), "pipe_rating_MPa", math.nan,
                                 0.0, 1e3, "constraints."),
        vapour_pressure_head_m=r.number(r.table(data, "constraints"),
                                        "vapour_pressure_head_m", math.nan, -10.4, 1e3,
                                        "constraints."),
        samples=r.integer(r.table(data, "doe"), "samples", 50, 2, "doe.", high=MAX_SAMPLES),
        surrogate=_plugin(r, data, "surrogate", "ltiwoa-bp"),
        optimiser=_plugin(r, data, "optimiser", "imocoa"),
        front_points=r.integer(verification, "front_points", 8, 1, "verification.",
                               high=1000),
        tolerance=r.number(verification, "tolerance", 0.05, 0.0, 10.0, "verification."),
        max_rounds=r.integer(verification, "max_rounds", 3, 1, "verification.", high=100),
        choose=verification.get("choose", "knee"),
        retries=r.integer(r.table(data, "execution"), "retries", 1, 0, "execution.",
                          high=10),
    )
    for name in ("setpoint_t_per_h", "pipe_rating_mpa", "vapour_pressure_head_m"):
        if math.isnan(getattr(study, name)):
            setattr(study, name, None)
    if not isinstance(study.choose, str) or study.choose not in ("A", "B", "C", "knee"):
        r.fail("verification.choose", f"= {study.choose!r}; expected A, B, C or knee")
    if study.choose != "knee" and SCHEME_OBJECTIVE[study.choose] not in study.objectives:
        r.fail("verification.choose", f"= {study.choose!r} needs objective "
                                      f"{SCHEME_OBJECTIVE[study.choose]!r}")
    flows = [n for n in study.objectives if n.endswith("_t_per_h")]
    if flows and study.setpoint_t_per_h is None:
        r.fail("setpoint_t_per_h", f"is missing (objectives {', '.join(flows)} need it)")
    transient = [s for s in study.scenarios if s.kind == "transient"]
    dynamic = set(DYNAMIC_OBJECTIVES)
    if dynamic & set(study.objectives) and not transient:
        r.fail("scenarios", "objectives " + ", ".join(sorted(dynamic & set(study.objectives)))
               + " need at least one transient scenario")
    _check_against_network(r, study, data)
    return study


class _Reader:
    """Typed look-ups that raise InputError naming the file and key."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, message: str):
        raise InputError(f"{self.path}: key {key!r}: {message}")

    def table(self, data: dict, key: str, prefix: str = "") -> dict:
        value = data.get(key, {})
        if not isinstance(value, dict):
            self.fail(prefix + key, f"must be a table, got {value!r}"[:200])
        return value

    def string(self, data: dict, key: str, prefix: str = "") -> str:
        if key not in data:
            self.fail(prefix + key, "is missing")
        if not isinstance(data[key], str) or not data[key]:
            self.fail(prefix + key, f"must be a non-empty string, got {data[key]!r}")
        return data[key]

    def number(self, data: dict, key: str, default, low: float, high: float,
               prefix: str = "") -> float:
        if key not in data:
            if default is None:
                self.fail(prefix + key, "is missing")
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and low <= value <= high):
            self.fail(prefix + key, f"must be a number in [{low}, {high}], got {value!r}")
        return float(value)

    def integer(self, data: dict, key: str, default: int, low: int, prefix: str = "",
                high: int | None = None) -> int:
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            self.fail(prefix + key, f"must be an integer >= {low}, got {value!r}")
        if high is not None and value > high:
            self.fail(prefix + key, f"must be an integer <= {high}, got {value!r}")
        return value

    def keys(self, data: dict, allowed, prefix: str = "") -> None:
        """Reject keys of ``data`` outside ``allowed``, with a close match."""
        for key in data:
            if key not in allowed:
                self.fail(prefix + key, f"unknown key{did_you_mean(key, allowed)}; expected "
                                        f"{'one of ' if len(allowed) > 1 else ''}"
                                        f"{', '.join(sorted(allowed))}")


def _network_path(r: _Reader, name: str) -> Path:
    candidate = (r.path.parent / name).resolve()
    if candidate.is_file():
        return candidate
    bundled = Path(str(importlib.resources.files("hydronet.networks") / Path(name).name))
    if bundled.is_file():
        return bundled
    r.fail("network", f"{name!r}: no such file (relative to the study file) and no bundled "
                      f"network of that name")


def _card(r: _Reader, card_id: str):
    cards = catalogue()
    if card_id not in cards:
        r.fail("card", f"{card_id!r} is not in the catalogue ({', '.join(sorted(cards))})")
    return cards[card_id]


def _locations(r: _Reader, data: dict) -> dict:
    table = r.table(data, "locations")
    given = [k for k in ("links", "valve_types", "tagged") if k in table]
    r.keys(table, {"links", "valve_types", "tagged"}, "locations.")
    if len(given) != 1:
        r.fail("locations", "give exactly one of links, valve_types, tagged")
    kind = given[0]
    value = table[kind]
    if kind == "tagged":
        r.string(table, "tagged", "locations.")
    elif not (isinstance(value, list) and value and all(isinstance(v, str) for v in value)):
        r.fail(f"locations.{kind}", f"must be a non-empty list of strings, got {value!r}")
    if kind == "valve_types":
        value = [v.upper() for v in value]
        bad = [v for v in value if v not in ("PRV", "PSV", "PBV", "FCV", "TCV", "GPV")]
        if bad:
            r.fail("locations.valve_types", f"{bad[0]!r} is not an EPANET valve type")
    return {kind: value}


def _variables(r: _Reader, data: dict, card) -> list[Variable]:
    table = r.table(data, "variables")
    if not table:
        r.fail("variables", "at least one design variable is needed")
    schema = SCHEMA[card.model]
    out = []
    for name, spec in table.items():
        where = f"variables.{name}"
        if not isinstance(spec, dict):
            r.fail(where, "must be a table with key, low, high, unit")
        r.keys(spec, {"key", "low", "high", "unit"}, where + ".")
        key = r.string(spec, "key", where + ".")
        if key not in schema or schema[key][0] is not float:
            r.fail(f"{where}.key", f"{key!r} is not a numeric parameter of card {card.id!r} "
                                   f"(model {card.model!r})")
        unit = spec.get("unit", "-")
        if not isinstance(unit, str) or unit not in UNITS:
            r.fail(f"{where}.unit", f"{unit!r}; expected one of {', '.join(UNITS)}")
        low = r.number(spec, "low", None, -1e12, 1e12, where + ".")
        high = r.number(spec, "high", None, -1e12, 1e12, where + ".")
        if not low < high:
            r.fail(where, f"needs low < high, got {low} and {high}")
        _, lo_si, hi_si, _ = schema[key]
        if low * UNITS[unit] < lo_si or high * UNITS[unit] > hi_si:
            r.fail(where, f"bounds {low}-{high} {unit} leave the card's range "
                          f"[{lo_si}, {hi_si}] (SI) of {key!r}")
        out.append(Variable(name, key, low, high, unit, UNITS[unit]))
    return out


def _scenarios(r: _Reader, data: dict) -> list[Scenario]:
    items = data.get("scenarios")
    if not isinstance(items, list) or not items:
        r.fail("scenarios", "needs at least one [[scenarios]] table")
    out, names = [], set()
    allowed = {"name", "kind", "reservoir_pressure_MPa", "reservoir_head_m", "head_offset_m",
               "duration_s", "dt_s", "events", "t_step_s", "band", "tail_s", "friction",
               "cavitation", "start_at"}
    for i, s in enumerate(items):
        where = f"scenarios[{i}]."
        if not isinstance(s, dict):
            r.fail(f"scenarios[{i}]", "must be a table")
        r.keys(s, allowed, where)
        name = r.string(s, "name", where)
        if name in names:
            r.fail(where + "name", f"{name!r} is used twice")
        names.add(name)
        kind = s.get("kind", "transient")
        if kind not in ("steady", "transient"):
            r.fail(where + "kind", f"= {kind!r}; expected 'steady' or 'transient'")
        if kind == "steady":
            dynamic_keys = sorted(set(s) & (allowed - STEADY_KEYS))
            if dynamic_keys:
                r.fail(where + dynamic_keys[0], "applies to transient scenarios only (this "
                                                "one is kind = \"steady\")")
        heads = {}
        for key, convert in (("reservoir_pressure_MPa", mpa_to_head),
                             ("reservoir_head_m", float)):
            tab = r.table(s, key) if key in s else {}
            for node, value in tab.items():
                r.number(tab, node, None, -1e4, 1e5, f"{where}{key}.")
                heads[node] = float(convert(value))
        scenario = Scenario(name=name, kind=kind, reservoir_heads=heads,
                            head_offset_m=r.number(s, "head_offset_m", 0.0, -1e4, 1e4, where))
        if "start_at" in s:
            try:
                scenario.start_at = parse_time(s["start_at"], "start_at")
            except InputError as exc:
                r.fail(where + "start_at", str(exc).removeprefix("start_at "))
        if kind == "transient":
            scenario.duration_s = r.number(s, "duration_s", None, 1e-6, 1e6, where)
            scenario.dt_s = r.number(s, "dt_s", math.nan, 1e-7, 1e3, where)
            scenario.dt_s = None if math.isnan(scenario.dt_s) else scenario.dt_s
            if scenario.dt_s and scenario.duration_s / scenario.dt_s > MAX_STEPS:
                r.fail(where + "dt_s", f"{scenario.duration_s} s at dt {scenario.dt_s} s is "
                                       f"more than {MAX_STEPS:,} steps")
            scenario.events = _events(r, s.get("events", []), where, scenario.duration_s)
            first = min((event_start(e) for e in scenario.events), default=0.0)
            scenario.t_step_s = r.number(s, "t_step_s", first, 0.0, scenario.duration_s, where)
            scenario.band = r.number(s, "band", 0.05, 1e-6, 1.0, where)
            scenario.tail_s = r.number(s, "tail_s", 0.5, 1e-6, scenario.duration_s, where)
            scenario.friction = s.get("friction", "quasi-steady")
            if scenario.friction not in FRICTION_MODELS:
                r.fail(where + "friction", f"= {scenario.friction!r}; expected one of "
                                           f"{', '.join(FRICTION_MODELS)}")
            scenario.cavitation = s.get("cavitation")
            if scenario.cavitation not in CAVITATION_MODELS:
                r.fail(where + "cavitation", f"= {scenario.cavitation!r}; expected one of "
                                             f"{', '.join(m for m in CAVITATION_MODELS if m)}")
            if scenario.t_step_s + scenario.tail_s > scenario.duration_s:
                r.fail(where + "duration_s", f"the run ({scenario.duration_s} s) must outlast "
                                             f"the step plus the tail window")
        out.append(scenario)
    return out


def _events(r: _Reader, events, where: str, duration: float) -> list[dict]:
    """Each event table checked against the transient's event vocabulary
    (:mod:`hydronet.transient.event_kinds`: every event the Python API has)."""
    if not isinstance(events, list):
        r.fail(where + "events", "must be a list of inline tables")
    out = []
    for j, e in enumerate(events):
        try:
            out.append(parse_event(e, duration, f"{where}events[{j}]."))
        except InputError as exc:
            raise InputError(f"{r.path}: {exc}") from None
    return out


def _objectives(r: _Reader, data: dict) -> list[str]:
    table = r.table(data, "objectives")
    names = table.get("names", ["response_time_s", "peak_flow_t_per_h", "flow_error_t_per_h"])
    if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
        r.fail("objectives.names", "must be a non-empty list of objective names")
    for n in names:
        if n not in OBJECTIVES:
            r.fail("objectives.names", f"{n!r}; expected some of {', '.join(OBJECTIVES)}")
    if len(set(names)) != len(names):
        r.fail("objectives.names", "lists an objective twice")
    return list(names)


def _plugin(r: _Reader, data: dict, key: str, default: str) -> dict:
    """The [surrogate] / [optimiser] table, its class built once here (with a throwaway
    seed) so that an unknown name or option stops the study before any simulation."""
    table = dict(r.table(data, key))
    name = table.get("name", default)
    if not isinstance(name, str) or not name:
        r.fail(f"{key}.name", f"must be a non-empty string, got {name!r}")
    table["name"] = name
    known = plugins.SURROGATES if key == "surrogate" else plugins.OPTIMISERS
    if name not in known and ":" not in name:
        r.fail(f"{key}.name", f"{name!r} is unknown{did_you_mean(name, known)}; expected one "
                              f"of {', '.join(known)} or 'module:Class'")
    if key == "surrogate":
        r.integer(table, "cv_folds", 5, 2, "surrogate.", high=1000)
        build = plugins.make_surrogate
    else:
        r.integer(table, "population", 40, 2, "optimiser.", high=100_000)
        r.integer(table, "generations", 60, 1, "optimiser.", high=100_000)
        build = plugins.make_optimiser
    cls = plugins._resolve(name, known, key, f"{r.path}: key '{key}.name'")
    fixed = {"name", "cv_folds"} if key == "surrogate" else {"name", "population",
                                                             "generations"}
    _check_options(r, key, cls, {k: v for k, v in table.items() if k not in fixed}, fixed)
    try:
        build(table, 0, f"{r.path}: key {key!r}")
    except InputError:
        raise
    except Exception as exc:  # the class refused its options in its own way
        r.fail(key, f"{name!r} refuses its options ({type(exc).__name__}: {exc})"[:400])
    return table


_SIMPLE_TYPES = {"int": (int,), "float": (int, float), "bool": (bool,), "str": (str,)}


def _check_options(r: _Reader, key: str, cls, options: dict, fixed_keys: set) -> None:
    """The options of a [surrogate]/[optimiser] table against the class's constructors:
    a name none of them declares (pymoo's algorithms swallow unknown keywords silently)
    and a value of the wrong simple type (int, float, bool, str) are refused."""
    declared: dict[str, inspect.Parameter] = {}
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if klass is object or init is None:
            continue
        try:
            params = inspect.signature(init).parameters
        except (TypeError, ValueError):
            return  # cannot inspect: the class checks its own options
        for pname, param in params.items():
            if param.kind not in (param.VAR_KEYWORD, param.VAR_POSITIONAL) and pname != "self":
                declared.setdefault(pname, param)
    declared.pop("seed", None)
    if key == "optimiser":
        declared.pop("pop_size", None)  # set by `population`
    names = {*declared, *fixed_keys}
    for option, value in options.items():
        if option not in declared:
            r.fail(f"{key}.{option}", f"unknown option of {cls.__name__}"
                                      f"{did_you_mean(option, names)}; expected "
                                      f"{', '.join(sorted(names))}")
        annotation = str(declared[option].annotation).replace(" | None", "")
        types = _SIMPLE_TYPES.get(annotation)
        if types and (not isinstance(value, types) or (
                isinstance(value, bool) and bool not in types)):
            r.fail(f"{key}.{option}", f"must be {annotation}, got {value!r}")


def _check_against_network(r: _Reader, study: Study, data: dict) -> None:
    """The ids a study names (locations, scenario reservoirs, event nodes) must be
    elements of its network, of the right kind: checked at load, before any simulation.
    Whether an ``outlet_pressure_error_m`` location is an EPANET PRV is
    :func:`hydronet.optimise.problem.resolve_locations`'s check (before any simulation
    too); a valve event's link is the transient's (each evaluation then fails and is
    reported in failures.csv)."""
    net = load_network(str(study.network), study.wave_speed)
    kinds = net.nodes["type"]
    kind, value = next(iter(study.locations.items()))
    if kind == "links":
        for link in value:
            if link not in net.valves.index:
                r.fail("locations.links", f"{link!r} is not a valve of {net.name}"
                                          f"{did_you_mean(link, net.valves.index)}")
    elif kind == "valve_types":
        if not net.valves["valve_type"].isin(value).any():
            r.fail("locations.valve_types", f"{net.name} has no valves of type "
                                            f"{'/'.join(value)}")
    elif not any(card.id == value for card in net.cards.values()):
        r.fail("locations.tagged", f"{net.name} has no links tagged {value!r}")

    def node_of(key: str, node, wanted: str) -> None:
        if not isinstance(node, str) or node not in kinds.index:
            r.fail(key, f"{node!r} is not a node of {net.name}"
                        f"{did_you_mean(str(node), kinds.index)}")
        if kinds[node] != wanted:
            r.fail(key, f"{node!r} is a {kinds[node]} of {net.name}, expected a {wanted}")

    for i, sc in enumerate(study.scenarios):
        where = f"scenarios[{i}]."
        for table in ("reservoir_pressure_MPa", "reservoir_head_m"):
            for node in data["scenarios"][i].get(table, {}):
                node_of(f"{where}{table}.{node}", node, "reservoir")
        for j, e in enumerate(sc.events):
            for key, element, wanted in element_ids(e):
                if wanted in ("reservoir", "junction"):
                    node_of(f"{where}events[{j}].{key}", element, wanted)


_NETWORKS: dict = {}  # per-process cache of loaded networks: (path, wave speed) -> Network


def load_network(path: str, wave_speed: float):
    """The network at ``path``, loaded once per process (callers must not mutate it)."""
    key = (path, wave_speed)
    if key not in _NETWORKS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _NETWORKS[key] = load(path, wave_speed=wave_speed)
    return _NETWORKS[key]
