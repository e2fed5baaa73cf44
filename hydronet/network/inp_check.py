"""A line-level check of the EPANET sections hydronet relies on, before wntr reads them.

wntr reports many input faults without a line number ("one or more errors in input
file") and accepts some that are physically meaningless (a pipe length of ``inf``, a
``nan`` elevation); this check finds the first fault it can name precisely: file, line,
section, element and what was expected. :func:`lines_of` splits text the way wntr does
(universal newlines) so that line numbers agree; :func:`locate` finds an element's line.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

MAX_ID = 31  # EPANET's longest id (MAXID)
# section -> (minimum fields, {0-based position: field name} of numbers, positions that
# must be > 0, positions that must be >= 0)
SPECS: dict[str, tuple[int, dict[int, str], tuple[int, ...], tuple[int, ...]]] = {
    "JUNCTIONS": (2, {1: "elevation", 2: "demand"}, (), ()),
    "RESERVOIRS": (2, {1: "head"}, (), ()),
    "TANKS": (7, {1: "elevation", 2: "initial level", 3: "minimum level",
                  4: "maximum level", 5: "diameter", 6: "minimum volume"}, (), (2, 3, 4, 5, 6)),
    "PIPES": (6, {3: "length", 4: "diameter", 5: "roughness", 6: "minor loss"}, (3, 4, 5),
              (6,)),
    "PUMPS": (4, {}, (), ()),
    "VALVES": (6, {3: "diameter", 6: "minor loss"}, (3,), (6,)),
    "EMITTERS": (2, {1: "coefficient"}, (), (1,)),
    "DEMANDS": (2, {1: "base demand"}, (), ()),
    "CURVES": (3, {1: "x value", 2: "y value"}, (), ()),
    "PATTERNS": (2, {}, (), ()),  # every field after the id is a multiplier
}
NODE_SECTIONS = ("JUNCTIONS", "RESERVOIRS", "TANKS")
LINK_SECTIONS = ("PIPES", "PUMPS", "VALVES")
VALVE_TYPES = {"PRV", "PSV", "PBV", "FCV", "TCV", "GPV"}
PIPE_STATUS = {"OPEN", "CLOSED", "CV"}
CONTROL_CHARACTERS = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")


def lines_of(text: str) -> list[str]:
    """The lines of ``text`` as wntr (Python's universal newlines) numbers them."""
    return re.split(r"\r\n|\r|\n", text)


def sections_of(text: str):
    """(line number, SECTION, tokens) of every data line, comments stripped, up to an
    [END] line (where EPANET and wntr stop reading)."""
    section = None
    for number, raw in enumerate(lines_of(text), start=1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        if line.startswith("["):
            section = line.split(None, 1)[0].strip("[]").upper()
            if section == "END":
                return
            continue
        yield number, section, line.split()


def locate(text: str) -> dict[tuple[str, str], int]:
    """(SECTION, id) -> the line defining it; for [TAGS]: ("TAGS NODE"/"TAGS LINK", id)."""
    found: dict[tuple[str, str], int] = {}
    for number, section, tokens in sections_of(text):
        if section == "TAGS" and len(tokens) >= 2:
            found.setdefault((f"TAGS {tokens[0].upper()}", tokens[1]), number)
        elif section:
            found.setdefault((section, tokens[0]), number)
    return found


def find_fault(path: Path, text: str) -> str | None:
    """The first precisely nameable fault of ``text`` as 'file:line: message', or None."""
    nodes: dict[str, int] = {}
    links: dict[str, int] = {}
    rows = []
    for number, section, tokens in sections_of(text):
        raw = " ".join(tokens)
        bad = CONTROL_CHARACTERS.search(raw)
        if bad:
            return f"{path}:{number}: control character {bad.group()!r} in " \
                   f"{'[' + section + '] ' if section else ''}line (binary data in a text file?)"
        if section in SPECS:
            rows.append((number, section, tokens))
    for number, section, tokens in rows:
        where = f"{path}:{number}: [{section}]"
        need, numeric, positive, non_negative = SPECS[section]
        if len(tokens) < need:
            return f"{where} expected at least {need} fields, found {len(tokens)}"
        if (section in NODE_SECTIONS or section in LINK_SECTIONS) and len(tokens[0]) > MAX_ID:
            return f"{where} id {tokens[0][:40]!r}... is longer than EPANET's " \
                       f"{MAX_ID} characters"
        numbers = range(1, len(tokens)) if section == "PATTERNS" else numeric
        for pos in numbers:
            if pos >= len(tokens):
                continue
            name = numeric.get(pos, "multiplier")
            value = _number(tokens[pos])
            if value is None:
                return f"{where} field {pos + 1} ({name}) of {tokens[0]!r} must be a " \
                       f"number, found {tokens[pos]!r}"
            if not math.isfinite(value):
                return f"{where} field {pos + 1} ({name}) of {tokens[0]!r} must be a " \
                       f"finite number, found {tokens[pos]!r}"
            if pos in positive and value <= 0.0:
                return f"{where} {_kind(section)} {tokens[0]!r} has {name} {tokens[pos]}; " \
                       f"expected a positive value"
            if pos in non_negative and value < 0.0:
                return f"{where} {_kind(section)} {tokens[0]!r} has {name} {tokens[pos]}; " \
                       f"expected a value >= 0"
        if section == "TANKS" and not float(tokens[3]) <= float(tokens[2]) <= float(tokens[4]):
            return f"{where} tank {tokens[0]!r} needs minimum level <= initial level <= " \
                   f"maximum level, found {tokens[3]}, {tokens[2]}, {tokens[4]}"
        if section in NODE_SECTIONS or section in LINK_SECTIONS:
            table = nodes if section in NODE_SECTIONS else links
            if tokens[0] in table:
                return f"{where} id {tokens[0]!r} is defined twice (first at line " \
                       f"{table[tokens[0]]})"
            table[tokens[0]] = number
    for number, section, tokens in rows:
        if section not in LINK_SECTIONS:
            continue
        where = f"{path}:{number}: [{section}]"
        for end in tokens[1:3]:
            if end not in nodes:
                return f"{where} link {tokens[0]!r} names unknown node {end!r}"
        if tokens[1] == tokens[2]:
            return f"{where} link {tokens[0]!r} starts and ends at node {tokens[1]!r}"
        if section == "PIPES" and len(tokens) > 7 and tokens[7].upper() not in PIPE_STATUS:
            return f"{where} pipe {tokens[0]!r} has status {tokens[7]!r}; expected Open, " \
                   f"Closed or CV"
        if section == "VALVES":
            kind = tokens[4].upper()
            if kind not in VALVE_TYPES:
                return f"{where} valve {tokens[0]!r} has unknown type {tokens[4]!r}; " \
                       f"expected one of {', '.join(sorted(VALVE_TYPES))}"
            setting = _number(tokens[5])
            if kind != "GPV" and (setting is None or not math.isfinite(setting)):
                return f"{where} field 6 (setting) of {tokens[0]!r} must be a finite " \
                       f"number, found {tokens[5]!r}"
        if section == "PUMPS":
            fault = _pump_fault(tokens)
            if fault:
                return f"{where} pump {tokens[0]!r}: {fault}"
    if not nodes:
        return f"{path}: no [JUNCTIONS], [RESERVOIRS] or [TANKS] entries"
    return None


def _pump_fault(tokens: list[str]) -> str | None:
    """What is wrong with a [PUMPS] line's keyword-value pairs, or None."""
    pairs = tokens[3:]
    if len(pairs) % 2:
        return f"keyword {pairs[-1]!r} has no value"
    for key, value in zip(pairs[::2], pairs[1::2], strict=True):
        key = key.upper()
        if key in ("POWER", "SPEED"):
            number = _number(value)
            if number is None or not math.isfinite(number) or number < 0.0 or (
                    key == "POWER" and number == 0.0):
                return f"{key} must be a finite {'positive' if key == 'POWER' else '>= 0'} " \
                       f"number, found {value!r}"
        elif key not in ("HEAD", "PATTERN"):
            return f"unknown keyword {key!r}; expected HEAD, POWER, SPEED or PATTERN"
    return None


def _kind(section: str) -> str:
    return {"JUNCTIONS": "junction", "RESERVOIRS": "reservoir", "TANKS": "tank",
            "PIPES": "pipe", "PUMPS": "pump", "VALVES": "valve", "EMITTERS": "emitter",
            "DEMANDS": "demand", "CURVES": "curve", "PATTERNS": "pattern"}[section]


def _number(token: str) -> float | None:
    try:
        return float(token)
    except ValueError:
        return None
