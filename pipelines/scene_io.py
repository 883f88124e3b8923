"""Reading scene files (TOML) and validating their sections.

Every section parser uses :func:`check_keys` so unknown keys are reported with their dotted
path and the allowed set, and :func:`pipelines.quantities.parse_quantity` for values with units.
"""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Iterable, Mapping


def load_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML scene file; a syntax error becomes a ``ValueError`` naming the file and line."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"scene file {str(p)!r} does not exist")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"scene file {str(p)!r} is not valid TOML: {exc}") from None


def check_keys(section: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
    """Raise ``ValueError`` if ``section`` holds a key outside ``allowed``.

    ``where`` is the dotted name of the section (``"drive"``, ``"magnets[2]"``) used in the message.
    """
    if not isinstance(section, Mapping):
        raise ValueError(f"[{where}] must be a table, got {type(section).__name__}")
    allowed = set(allowed)
    for key in section:
        if key not in allowed:
            raise ValueError(f"unknown key {where}.{key}; allowed in [{where}]: {', '.join(sorted(allowed))}")


def require(section: Mapping[str, Any], key: str, where: str) -> Any:
    """Return ``section[key]`` or raise ``ValueError`` saying the key is required."""
    if key not in section:
        raise ValueError(f"missing key {where}.{key} (required)")
    return section[key]


def choice(value: Any, allowed: Iterable[str], key: str) -> str:
    """Validate an enumerated option."""
    allowed = list(allowed)
    if value not in allowed:
        raise ValueError(f"{key} = {value!r} is not allowed; choose one of: {', '.join(map(str, allowed))}")
    return value
