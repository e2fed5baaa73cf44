"""Reading hydronet's TOML files (sidecars, component cards, study definitions) strictly.

Every error is one line naming the file, the table and the key, with a close match for a
misspelt name (``did you mean `inertia_kg_m2`?``). :func:`read_toml` parses;
:class:`Strict` checks tables, keys and types against what the file may hold.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from collections.abc import Iterable
from pathlib import Path

from hydronet.errors import InputError

EPANET_HEADERS = re.compile(r"(?im)^\s*\[(TITLE|JUNCTIONS|RESERVOIRS|TANKS|PIPES|PUMPS|VALVES|"
                            r"OPTIONS|COORDINATES|END)\]\s*$")


def read_toml(path: str | Path, what: str) -> dict:
    """The parsed contents of the TOML file ``path``; InputError naming the file if it is
    missing ("no such <what> file"), not text, not valid TOML, or an EPANET .inp file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a {what} TOML file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the {what} file: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a text (UTF-8) file, expected a {what} TOML file "
                         f"(undecodable byte at offset {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        if len(EPANET_HEADERS.findall(text)) >= 2:
            raise InputError(f"{path}: expected a {what} TOML file, got what looks like an "
                             f"EPANET .inp file") from None
        raise InputError(f"{path}: invalid TOML: {exc}") from None


def did_you_mean(word: str, options: Iterable[str], brackets: bool = False) -> str:
    """' (did you mean `x`?)' for the closest of ``options`` to ``word``, or ''.

    A word that begins exactly one option (a key without its unit suffix: ``inertia`` for
    ``inertia_kg_m2``) names that option; otherwise the closest by difflib."""
    word = str(word)
    options = [str(o) for o in options]
    extended = [o for o in options if len(word) >= 2 and o.startswith(word) and o != word]
    cutoff = 0.5 if len(word) <= 4 else 0.6  # short ids: one wrong character is a match
    close = extended if len(extended) == 1 else \
        difflib.get_close_matches(word, options, n=1, cutoff=cutoff)
    if not close:
        return ""
    return f" (did you mean `[{close[0]}]`?)" if brackets else f" (did you mean `{close[0]}`?)"


def listing(options: Iterable[str], limit: int = 12) -> str:
    """Up to ``limit`` of ``options``, sorted, comma-separated ('... N more')."""
    items = sorted(str(o) for o in options)
    if len(items) > limit:
        return ", ".join(items[:limit]) + f" ... ({len(items) - limit} more)"
    return ", ".join(items)


def type_name(value) -> str:
    """How TOML would call the type of ``value`` (for 'expected a table, got a number')."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


class Strict:
    """Checks of one TOML file's contents; every failure is an InputError
    ``<file>: [<table>] key `<key>`: <message>``."""

    def __init__(self, path: str | Path, what: str):
        self.path = Path(path)
        self.what = what

    def where(self, table: str, key: str | None = None) -> str:
        """'<file>: [table] key `key`' (the top level has no table)."""
        out = f"{self.path}:"
        if table:
            out += f" [{table}]"
        if key is not None:
            out += f" key `{key}`"
        return out

    def fail(self, table: str, key: str | None, message: str):
        where = self.where(table, key)
        raise InputError(f"{where} {message}" if where.endswith(":") else f"{where}: {message}")

    def keys(self, data: dict, allowed: Iterable[str], table: str = "",
             tables: Iterable[str] = ()) -> None:
        """Reject keys of ``data`` outside ``allowed`` (``tables``: the names that are
        sub-tables, reported as [table])."""
        allowed = set(allowed)
        tables = set(tables)
        for key in data:
            if key in allowed:
                continue
            value = data[key]
            if isinstance(value, dict):
                name = f"{table}.{key}" if table else key
                hint = did_you_mean(key, tables, brackets=True) or did_you_mean(key, allowed)
                raise InputError(f"{self.path}: unknown table [{name}]{hint}; a {self.what} "
                                 f"has {self._expected(allowed, tables, table)}")
            hint = did_you_mean(key, allowed)
            self.fail(table, key, f"unknown key{hint}; expected "
                                  f"{self._expected(allowed, tables, table)}")

    @staticmethod
    def _expected(allowed: set, tables: set, table: str) -> str:
        plain = [k for k in allowed if k not in tables]
        subs = [f"[{table + '.' if table else ''}{t}]" for t in sorted(tables)]
        parts = ([listing(plain)] if plain else []) + subs
        return ", ".join(parts) if parts else "no keys"

    def table(self, data: dict, key: str, table: str = "", shape: str = "") -> dict:
        """``data[key]`` (default {}), which must be a table."""
        value = data.get(key, {})
        if not isinstance(value, dict):
            name = f"{table}.{key}" if table else key
            self.fail(table, key, f"expected a table [{name}]{' ' + shape if shape else ''}, "
                                  f"got {type_name(value)} ({value!r})")
        return value

    def number(self, data: dict, key: str, table: str = "", low: float = -math.inf,
               high: float = math.inf, default=None, unit: str = "",
               low_open: bool = False) -> float | None:
        """``data[key]`` as a finite float in [low, high] (``low_open``: (low, high]);
        ``default`` when absent."""
        if key not in data:
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(table, key, f"expected a number{' of ' + unit if unit else ''}, got "
                                  f"{type_name(value)} ({value!r})")
        value = float(value)
        below = value <= low if low_open else value < low
        if not math.isfinite(value) or below or value > high:
            bracket = "(" if low_open else "["
            self.fail(table, key, f"{value!r} is not a finite number in {bracket}{low:g}, "
                                  f"{high:g}]{' ' + unit if unit else ''}")
        return value

    def string(self, data: dict, key: str, table: str = "", default=None,
               choices: Iterable[str] | None = None) -> str | None:
        """``data[key]`` as a non-empty string (one of ``choices`` when given)."""
        if key not in data:
            return default
        value = data[key]
        if not isinstance(value, str) or not value:
            self.fail(table, key, f"expected a non-empty string, got {type_name(value)} "
                                  f"({value!r})")
        if choices is not None:
            choices = list(choices)
            if value not in choices:
                self.fail(table, key, f"{value!r} is unknown{did_you_mean(value, choices)}; "
                                      f"expected one of {listing(choices)}")
        return value

    def numbers(self, data: dict, key: str, table: str = "", minimum: int = 1) -> list | None:
        """``data[key]`` as a list of at least ``minimum`` finite numbers."""
        if key not in data:
            return None
        value = data[key]
        if not (isinstance(value, list) and len(value) >= minimum and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in value)):
            self.fail(table, key, f"expected an array of at least {minimum} finite numbers, "
                                  f"got {value!r}"[:300])
        return [float(v) for v in value]
