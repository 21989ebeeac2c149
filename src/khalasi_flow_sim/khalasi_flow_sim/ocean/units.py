"""Units of velocity and coordinate variables, converted by pint with cf-xarray's CF unit registry.

The registry reads UDUNITS spellings (``m s-1``, ``cm s-1``, ``meter second-1``,
``knots``, ``km/h``); a unit is accepted when its dimensionality is a speed
(or a length, for projected coordinates), so ``furlongs/fortnight`` converts
and ``degC`` is refused.  Factors are rounded to 15 significant digits so a
decimal factor (``cm s-1`` -> 0.01) is the decimal number, not pint's nearest
float product.
"""
from __future__ import annotations

import re


def _registry():
    from cf_xarray.units import units

    return units


def _factor(units: str, dimensionality: str, target: str) -> float | None:
    s = (units or "").strip()
    if not s:
        return None
    ureg = _registry()
    try:
        q = ureg.Quantity(1.0, s)
        if not q.check(dimensionality):
            return None
        return float(f"{q.to(target).magnitude:.15g}")
    except Exception:  # noqa: BLE001 - pint raises several types for an unparsable unit; all mean "not a unit"
        return None


def speed_factor(units: str) -> float | None:
    """Factor to m/s for a speed unit string, or None when it is not a speed."""
    f = _factor(units, "[length]/[time]", "m/s")
    if f is None:
        # "m/sec", "cm/sec": spellings pint's CF registry does not know
        f = _factor(re.sub(r"\bsecs?\b", "s", units or ""), "[length]/[time]", "m/s")
    return f


def length_factor(units: str) -> float | None:
    """Factor to metres for a length unit string, or None when it is not a length."""
    return _factor(units, "[length]", "m")


def speed_units_from_long_name(long_name: str) -> tuple[str, float] | None:
    """A unit in parentheses in a long_name ("eastward_sea_water_velocity (m/s)"), with its factor."""
    m = re.search(r"\(([^)]*)\)", long_name or "")
    if not m:
        return None
    f = speed_factor(m.group(1))
    return (m.group(1), f) if f is not None else None
