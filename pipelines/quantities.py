"""Scene quantities: plain SI numbers or strings with units ("15.875 mm", "1.37 T", "3 kHz")."""
from __future__ import annotations

import re

# factor to SI for each accepted unit, grouped by dimension so a wrong dimension is reported
_UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "nm": 1e-9},
    "force": {"N": 1.0, "mN": 1e-3, "kN": 1e3},
    "field": {"T": 1.0, "mT": 1e-3},
    "frequency": {"Hz": 1.0, "kHz": 1e3, "MHz": 1e6},
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9},
    "stiffness": {"N/m": 1.0},
    "density": {"kg/m^3": 1.0, "kg/m3": 1.0, "g/cm^3": 1e3, "g/cm3": 1e3},
    "angle": {"rad": 1.0, "deg": 3.141592653589793 / 180.0},
    "field_strength": {"A/m": 1.0, "kA/m": 1e3},
    "torque_stiffness": {"N*m": 1.0, "Nm": 1.0, "N m": 1.0},
}

_NUM = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def parse_quantity(value, dimension: str | None = None, *, key: str = "value") -> float:
    """Return ``value`` in SI units.

    Parameters
    ----------
    value : float | int | str
        A number (taken as SI) or a string ``"<number> <unit>"``.
    dimension : str, optional
        Expected dimension (a key of the unit table: ``"length"``, ``"force"``, ``"field"``,
        ``"frequency"``, ``"time"``, ``"pressure"``, ...). A unit of another dimension is an error.
    key : str
        Name of the scene key, used in error messages.
    """
    if isinstance(value, bool):
        raise ValueError(f"{key} = {value!r}: expected a number or a string with units")
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"{key} = {value!r}: expected a number or a string with units")
    m = _NUM.match(value)
    if not m:
        raise ValueError(f"{key} = {value!r}: expected '<number> <unit>', e.g. '15.875 mm'")
    number, unit = float(m.group(1)), m.group(2)
    if unit == "":
        return number
    dims = [dimension] if dimension else list(_UNITS)
    for d in dims:
        if unit in _UNITS.get(d, {}):
            return number * _UNITS[d][unit]
    allowed = ", ".join(_UNITS[dimension]) if dimension in _UNITS else "see pipelines.quantities"
    raise ValueError(f"{key} = {value!r}: unit {unit!r} is not a {dimension or 'known'} unit; allowed: {allowed}")
