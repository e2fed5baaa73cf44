"""The component catalogue: one TOML card per catalogued product (docs/design.md).

A card names its ``model`` (see :mod:`hydronet.elements.valve_family` for the models and
their keys), its parameters in SI with the unit in the key, its curves, and a ``source``
for every published number::

    id = "gate-wedge"
    model = "gate"
    description = "Wedge gate valve, full bore"
    stroke_time_s = 60.0
    source = "..."
    [curve]
    opening = [0.25, 0.5, 0.75, 1.0]
    loss_coefficient = [24.0, 4.5, 0.9, 0.17]
    source = "..."

Cards are assigned to EPANET links by the .inp's own ``[TAGS]`` section
(``LINK  V1  gate-wedge``) or by the sidecar TOML, which may override parameters::

    [valves.V1]
    card = "gate-wedge"
    stroke_time_s = 20.0
"""

from __future__ import annotations

import importlib.resources
import math
import numbers
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from hydronet.elements import pilot_valve, turbine, valve_family
from hydronet.elements.surge_devices import KINDS
from hydronet.errors import InputError
from hydronet.network.sidecar import SITE_KEYS
from hydronet.network.toml_file import did_you_mean, read_toml
from hydronet.units import RHO_WATER, G


@dataclass(frozen=True)
class Card:
    """A validated component card. ``params`` holds the model's keys (nested tables
    flattened as ``table.key``); ``sources`` every ``source`` string by table."""

    id: str
    model: str
    params: dict
    description: str = ""
    sources: dict = field(default_factory=dict)
    path: Path | None = None

    def curve(self) -> valve_family.ValveCurve:
        """The card's τ(s) curve."""
        return valve_family.curve_of(self.model, self.params)

    def with_overrides(self, overrides: dict, where: str) -> Card:
        """A copy with some parameters replaced (validated again); ``where`` names the
        file the overrides came from, for errors."""
        merged = dict(self.params)
        merged.update(_flatten(overrides))
        params = _validate(self.id, self.model, merged, where)
        return Card(self.id, self.model, params, self.description, self.sources, self.path)


def load_card(path: str | Path) -> Card:
    """Read and validate one card file."""
    path = Path(path)
    data = read_toml(path, "card")
    where = f"card {data.get('id', path.stem)!r} ({path})"
    for key in ("id", "model"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise InputError(f"{where}: key {key!r} is missing or not a string")
    model = data["model"]
    if model not in valve_family.SCHEMA:
        raise InputError(f"{where}: unknown model {model!r}"
                         f"{did_you_mean(model, valve_family.SCHEMA)}; expected one of "
                         f"{', '.join(valve_family.SCHEMA)}")
    if not isinstance(data.get("description", ""), str):
        raise InputError(f"{where}: key 'description' must be a string")
    flat = _flatten(data)
    sources = {k: v for k, v in flat.items() if k.split(".")[-1] == "source"}
    if not sources:
        raise InputError(f"{where}: no 'source' given for its numbers")
    for key, value in sources.items():
        if not isinstance(value, str) or not value.strip():
            raise InputError(f"{where}: key {key!r} must be a non-empty string (the "
                             f"reference of the numbers)")
    params = {k: v for k, v in flat.items()
              if k not in ("id", "model", "description") and k.split(".")[-1] != "source"}
    return Card(id=data["id"], model=model, params=_validate(data["id"], model, params, where),
                description=str(data.get("description", "")), sources=sources, path=path)


class Catalogue(dict):
    """Cards by id. A card file that does not load is kept aside in ``broken`` (id -> its
    error): ``id in catalogue`` is True and looking it up raises that error, so a broken
    card stops only what uses it; iterating shows the good cards only."""

    def __init__(self, cards: dict, broken: dict):
        super().__init__(cards)
        self.broken = dict(broken)

    def __contains__(self, key) -> bool:
        return super().__contains__(key) or key in self.broken

    def __missing__(self, key):
        if key in self.broken:
            raise InputError(self.broken[key])
        raise KeyError(key)

    def get(self, key, default=None):
        """The card ``key``; a broken card raises its error."""
        if key in self.broken:
            raise InputError(self.broken[key])
        return super().get(key, default)

    def unknown(self, name: str, what: str = "card") -> str:
        """'<what> 'x' is not in the catalogue (did you mean ...?)' for an unknown id."""
        return f"{what} {name!r} is not in the catalogue{did_you_mean(name, self)} " \
               f"({', '.join(sorted(self))})"


def catalogue(*folders: str | Path) -> Catalogue:
    """Every card shipped with hydronet, plus those in ``folders``, by id. A card that
    does not load (bad TOML, unknown key, a value out of range, an id defined twice) is
    set aside with its error (:class:`Catalogue`): only its users fail."""
    paths = [Path(str(p)) for p in importlib.resources.files("hydronet.components").iterdir()
             if str(p).endswith(".toml")]
    for folder in folders:
        paths += sorted(Path(folder).glob("*.toml"))
    cards: dict[str, Card] = {}
    broken: dict[str, str] = {}
    for path in sorted(paths):
        try:
            card = load_card(path)
        except InputError as exc:
            broken[_card_id_of(path)] = str(exc)
            continue
        if card.id in broken:
            continue
        if card.id in cards and cards[card.id].path != path:
            broken[card.id] = f"{path}: card id {card.id!r} already defined in " \
                              f"{cards.pop(card.id).path}"
            continue
        cards[card.id] = card
    return Catalogue(cards, broken)


def _card_id_of(path: Path) -> str:
    """The id a card file claims (its ``id`` line), else its file name's stem."""
    try:
        claimed = tomllib.loads(path.read_text(encoding="utf-8")).get("id")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        claimed = None
    return claimed if isinstance(claimed, str) and claimed else path.stem


def assign(net, link: str, card: str | Card, **overrides) -> Card:
    """Put a card (an id from the catalogue, or a Card) on a link of ``net``, with
    parameter overrides, as the .inp's ``[TAGS]`` or the sidecar would; a ``pilot_prv``
    card on an EPANET PRV gets its pilot spring set to the PRV's setting unless
    ``pilot_spring_preload_m`` is given. Returns the card now on the link."""
    net.link_kind(link)
    if isinstance(card, str):
        known = catalogue()
        if card not in known:
            raise InputError(known.unknown(card))
        card = known[card]
    if overrides:
        card = card.with_overrides(overrides, f"assign({link!r})")
    if card.model in valve_family.TURBINE_MODELS and net.link_kind(link) != "valve":
        raise InputError(f"assign({link!r}): turbine card {card.id!r} on a "
                         f"{net.link_kind(link)}; put it on an EPANET valve (GPV or TCV)")
    if (card.model == "pilot_prv" and link in net.valves.index
            and net.valves.loc[link, "valve_type"] == "PRV"
            and "pilot_spring_preload_m" not in overrides):
        card = set_to_setting(card, float(net.valves.loc[link, "setting"]), link, net.name)
    net.cards[link] = card
    return card


def device_parameters(card: str, overrides: dict, where: str) -> tuple[str, dict]:
    """(model, parameters) of the surge device of catalogue ``card`` with ``overrides``:
    the card's parameters with the overrides checked and applied, plus the site keys
    (``level_m``, ``bottom_m``) that belong to where it stands. InputError names ``where``."""
    cards = catalogue()
    if card not in cards or cards[card].model not in KINDS:
        raise InputError(f"{where}: {card!r} is not a surge-device card of the catalogue")
    given = {k: v for k, v in overrides.items() if v is not None}
    site = {k: given.pop(k) for k in SITE_KEYS if k in given}
    return cards[card].model, {**cards[card].with_overrides(given, where).params, **site}


def set_to_setting(card: Card, setting_m: float, link: str, where: str) -> Card:
    """A pilot PRV card, its pilot spring set (as a fitter would) to hold an EPANET PRV
    setting [m of water] (``elements.pilot_valve.preload_for_setpoint``)."""
    preload = pilot_valve.preload_for_setpoint(card.params, RHO_WATER * G * setting_m)
    if preload <= 0.0:
        raise InputError(f"{where}: PRV {link!r} setting {setting_m:.2f} m is below what the "
                         f"pilot spring of card {card.id!r} can hold; use a softer spring")
    return card.with_overrides({"pilot_spring_preload_m": preload},
                               f"{where}: {link} set to its EPANET setting")


def _as_float(value) -> float:
    """float(value), ±inf for an integer too large for a float."""
    try:
        return float(value)
    except OverflowError:
        return math.copysign(math.inf, value)


def _flatten(data: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _validate(card_id: str, model: str, params: dict, where: str) -> dict:
    schema = valve_family.SCHEMA[model]
    unknown = sorted(set(params) - set(schema))
    if unknown:
        key = unknown[0]
        tables = {k.rsplit(".", 1)[0] for k in schema if "." in k}
        if "." in key and key.rsplit(".", 1)[0] not in tables:
            table = key.rsplit(".", 1)[0]
            raise InputError(f"{where}: unknown table [{table}]"
                             f"{did_you_mean(table, tables, brackets=True)} for model "
                             f"{model!r}; expected keys {', '.join(sorted(schema))}")
        raise InputError(f"{where}: unknown key {key!r}{did_you_mean(key, schema)} for model "
                         f"{model!r}; expected {', '.join(sorted(schema))}")
    clean = {}
    for key, (kind, low, high, required) in schema.items():
        if key not in params:
            if required:
                raise InputError(f"{where}: key {key!r} is missing")
            continue
        value = params[key]
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise InputError(f"{where}: key {key!r} must be a number, got {value!r}")
            value = _as_float(value)
            if not (math.isfinite(value) and low <= value <= high):
                raise InputError(f"{where}: key {key!r} = {value} is outside [{low}, {high}]")
        elif kind is list:
            if not isinstance(value, list) or len(value) < 2 or not all(
                    isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value):
                raise InputError(f"{where}: key {key!r} must be a list of at least two "
                                 f"numbers")
            value = [_as_float(v) for v in value]
            if not all(low <= v <= high for v in value):
                raise InputError(f"{where}: key {key!r} has values outside [{low}, {high}]")
        elif kind is str and not isinstance(value, str):
            raise InputError(f"{where}: key {key!r} must be a string, got {value!r}")
        clean[key] = value
    if model in valve_family.TABLE_MODELS:
        s, k = clean["curve.opening"], clean["curve.loss_coefficient"]
        if len(s) != len(k):
            raise InputError(f"{where}: curve.opening and curve.loss_coefficient differ in "
                             f"length ({len(s)} and {len(k)})")
        if sorted(s) != s or len(set(s)) != len(s) or s[-1] != 1.0:
            raise InputError(f"{where}: curve.opening must increase strictly and end at 1.0")
        if any(b > a for a, b in zip(k, k[1:], strict=False)) or min(k) <= 0.0:
            raise InputError(f"{where}: curve.loss_coefficient must be positive and fall as "
                             f"the valve opens")
    if model in valve_family.PILOT_MODELS:
        pilot_valve.check_port_tables(clean, where)
    if model in valve_family.TURBINE_MODELS:
        turbine.check_card(clean, where)
    if model == "globe" and clean["trim"] not in valve_family.TRIMS:
        raise InputError(f"{where}: key 'trim' = {clean['trim']!r}; expected one of "
                         f"{', '.join(valve_family.TRIMS)}")
    return clean
