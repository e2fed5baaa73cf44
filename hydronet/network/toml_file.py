"""Reading hydronet's TOML files (sidecars, component cards, study definitions) with errors
that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path

from hydronet.errors import InputError


def read_toml(path: str | Path, what: str) -> dict:
    """The parsed contents of the TOML file ``path``; InputError naming the file if it is
    missing ("no such <what> file") or not valid TOML."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what} file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: invalid TOML: {exc}") from None
