"""The element kinds the engine knows, and their integer codes (assigned here, once).

The engine's node kinds, two-port devices (zero-length links solved in the device
clusters), surge-protection devices at nodes, and the pipes' unsteady friction and cavity
models. Each kind is one
module of ``hydronet.elements``; ``elements.dispatch`` is the only compiled module that
branches over the device codes. To add a kind: write its module, add its line here and its
branch in ``dispatch`` (and its card in ``components/``). The pipe models' codes select
their compiled updates in ``transient.kernels`` (``pipe_interiors_x``, the pipe ends), each
update living in its model's module (``unsteady_friction``, ``cavity``).
"""

from __future__ import annotations

from types import ModuleType

from hydronet.elements import (
    air_valve,
    air_vessel,
    pilot_valve,
    pump,
    relief_valve,
    rigid_column,
    surge_anticipator,
    surge_tank,
    turbine,
    valve,
)

# ---- node kinds (the engine's ``Nodes.type``; the frequency view's nodes likewise): a
# junction (``elements.junction``: demand, orifice), a reservoir (fixed head), a tank (its
# level follows its inflow), a node no open link reaches
JUNCTION, RESERVOIR, TANK, INACTIVE = 0, 1, 2, 3
NODE_KINDS: dict[str, int] = {"junction": JUNCTION, "reservoir": RESERVOIR, "tank": TANK}

# ---- two-port devices: code -> (name, module holding its law)
VALVE, PUMP, CHECK, PILOT, TURBINE, RIGID = 0, 1, 2, 3, 4, 5
DEVICE_KINDS: dict[int, tuple[str, ModuleType]] = {
    VALVE: ("valve", valve),  # every EPANET valve held at an opening τ(t) (valve_family cards)
    PUMP: ("pump", pump),  # Suter four-quadrant pump with its inertia and check valve
    CHECK: ("check", valve),  # check valve: a valve law that shuts on reverse flow
    PILOT: ("pilot", pilot_valve),  # pilot-operated control valve with internal dynamics
    TURBINE: ("turbine", turbine),  # Francis turbine: hill chart by gate, inertia, rejection
    RIGID: ("rigid_column", rigid_column),  # a short pipe lumped: inertance and friction
}
DYNAMIC = frozenset({PILOT})  # kinds with internal state advanced inside the step
SPEED = frozenset({PUMP, TURBINE})  # kinds with a speed ratio among the cluster's unknowns

# ---- surge devices at nodes: model name -> (code, module)
SURGE_TANK, ONE_WAY_TANK, AIR_VESSEL, RELIEF_VALVE, AIR_VALVE, SURGE_ANTICIPATOR = range(6)
SURGE_KINDS: dict[str, tuple[int, ModuleType]] = {
    "surge_tank": (SURGE_TANK, surge_tank),
    "one_way_tank": (ONE_WAY_TANK, surge_tank),
    "air_vessel": (AIR_VESSEL, air_vessel),
    "relief_valve": (RELIEF_VALVE, relief_valve),
    "air_valve": (AIR_VALVE, air_valve),
    "surge_anticipator": (SURGE_ANTICIPATOR, surge_anticipator),
}
STORING = frozenset({SURGE_TANK, ONE_WAY_TANK, AIR_VESSEL})  # can supply a demand

# ---- pipe models (Models.mode[0], Models.mode[1]): friction option -> code, cavity option
# -> code; the laws and their compiled updates are in unsteady_friction.py and cavity.py
QUASI_STEADY, BRUNONE, WEIGHTING = 0, 1, 2
FRICTION_KINDS: dict[str, int] = {
    "quasi-steady": QUASI_STEADY,  # the pipe's steady law at the instantaneous flow
    "none": QUASI_STEADY,  # (frictionless: the steady law with R = 0)
    "brunone": BRUNONE,  # instantaneous-acceleration term, centred on the new point
    "zielke": WEIGHTING,  # laminar weighting function, recursive exponential terms
    "vardy-brown": WEIGHTING,  # smooth-pipe turbulent weighting function, likewise
}
NO_CAVITY, DVCM, DGCM = 0, 1, 2
CAVITY_KINDS: dict[str | None, int] = {
    None: NO_CAVITY,  # liquid throughout (heads below vapour are reported, not modelled)
    "dvcm": DVCM,  # discrete vapour cavities at every section
    "dgcm": DGCM,  # discrete free-gas cavities at every section
}


def surge_code(kind: str) -> int:
    """The code of surge-device model ``kind`` (KeyError if unknown)."""
    return SURGE_KINDS[kind][0]


def surge_module(kind: str) -> ModuleType:
    """The module of surge-device model ``kind`` (KeyError if unknown)."""
    return SURGE_KINDS[kind][1]


def surge_schema() -> dict[str, dict]:
    """Card keys of every surge-device model (model -> key -> (type, min, max, required))."""
    return {kind: module.SCHEMA[kind] for kind, (_, module) in SURGE_KINDS.items()}


def surge_quantities(kind: str) -> tuple:
    """The names of the three recorded slots of surge-device model ``kind`` (None: unused)."""
    return SURGE_KINDS[kind][1].QUANTITIES
