"""Quantities with unit suffixes at the CLI and file edges ("1.3mm", "70mL/min", "9.6g").

Everything inside shellgrip is SI; :func:`parse_quantity` converts a string with an
optional suffix to SI for a given kind of quantity.  A bare number is read in the kind's
default CLI unit (documented per option), which need not be SI (e.g. theta in degrees).
"""

from __future__ import annotations

import math
import re

# factor to SI for each accepted suffix, per kind of quantity
_UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "in": 0.0254},
    "volume": {"m3": 1.0, "L": 1e-3, "l": 1e-3, "mL": 1e-6, "ml": 1e-6, "uL": 1e-9,
               "ul": 1e-9, "cc": 1e-6},
    "flow": {"m3/s": 1.0, "mL/min": 1e-6 / 60, "ml/min": 1e-6 / 60, "mL/s": 1e-6,
             "ml/s": 1e-6, "uL/min": 1e-9 / 60, "ul/min": 1e-9 / 60, "mL/hr": 1e-6 / 3600,
             "ml/hr": 1e-6 / 3600, "L/min": 1e-3 / 60},
    "mass": {"kg": 1.0, "g": 1e-3, "mg": 1e-6},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "mbar": 100.0, "bar": 1e5,
                 "mmH2O": 9.80665, "psi": 6894.757},
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180},
    "speed": {"m/s": 1.0, "mm/s": 1e-3, "cm/s": 1e-2},
    "frequency": {"Hz": 1.0, "kHz": 1e3},
}

_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S*)\s*$")


class UnitError(ValueError):
    """A quantity string that cannot be read."""


def parse_quantity(text: str | float, kind: str, default_unit: str | None = None) -> float:
    """Parse ``"1.3mm"`` (kind ``"length"``) into SI (0.0013).

    Args:
        text: number with optional unit suffix, or a number.
        kind: one of ``length, volume, flow, mass, pressure, time, angle, speed, frequency``.
        default_unit: the unit of a bare number (default: the SI unit of the kind).
    """
    if kind not in _UNITS:
        raise UnitError(f"unknown quantity kind {kind!r}")
    table = _UNITS[kind]
    if isinstance(text, (int, float)):
        value, unit = float(text), ""
    else:
        m = _NUMBER.match(str(text))
        if not m:
            raise UnitError(f"cannot read {text!r} as a {kind} (expected e.g. "
                            f"'{_example(kind)}')")
        value, unit = float(m.group(1)), m.group(2)
    if not math.isfinite(value):
        raise UnitError(f"{text!r} is not a finite {kind}")
    if unit == "":
        unit = default_unit or next(iter(table))
    if unit not in table:
        raise UnitError(f"unknown {kind} unit {unit!r} in {text!r}; use one of "
                        f"{', '.join(table)}")
    return value * table[unit]


def _example(kind: str) -> str:
    return {"length": "1.3mm", "volume": "25mL", "flow": "70mL/min", "mass": "9.6g",
            "pressure": "2kPa", "time": "300s", "angle": "90deg", "speed": "8cm/s",
            "frequency": "200Hz"}[kind]


def parse_range(text: str, count_default: int | None = None) -> tuple[float, float, int | None]:
    """Parse ``"a:b"`` or ``"a:b:n"`` into (a, b, n) (n None when absent)."""
    parts = text.split(":")
    try:
        if len(parts) == 2:
            return float(parts[0]), float(parts[1]), count_default
        if len(parts) == 3:
            return float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError as exc:
        raise UnitError(f"cannot read range {text!r}: {exc}") from None
    raise UnitError(f"range must be 'start:stop' or 'start:stop:count', got {text!r}")
