"""The time axis: CF decoding (units and calendar by cftime), fill values, and the checks a record must pass.

Times become float seconds since 1970-01-01 in the file's calendar, so files
with different reference dates combine on one axis.  Rules, in order:

* a time value that is missing (``_FillValue``, NaN; it would decode as NaT) is
  recovered from the regular spacing of the others when they are regular
  (within 1 % of one step), else its frame is dropped; either way with a
  warning naming the frames;
* times that go back, or repeat, are refused (:class:`FlowError` naming the
  frames): a re-sort would silently reorder the flow, a "duplicate" may be a
  wrapped axis;
* a single time step is accepted as a steady flow, with a warning.
"""
from __future__ import annotations

import numpy as np

from ..field import FlowError
from . import attr, warn

EPOCH = "seconds since 1970-01-01 00:00:00"


def decode_seconds(values, units: str, calendar: str | None, where: str, name: str) -> np.ndarray:
    """Float seconds since 1970-01-01 of CF time ``values`` (NaN stays NaN); FlowError on units it cannot read."""
    import cftime

    vals = np.asarray(values, dtype=np.float64)
    out = np.full(vals.shape, np.nan)
    ok = np.isfinite(vals)
    cal = (calendar or "standard").strip().lower() or "standard"
    if " since " not in (units or ""):
        raise FlowError(f"{where}: variable {name!r}: time units {units!r} are not '<seconds|minutes|hours|days> "
                        "since <date>'")
    try:
        if ok.any():
            dates = cftime.num2date(vals[ok], units, cal, only_use_cftime_datetimes=True)
            out[ok] = cftime.date2num(dates, EPOCH, cal)
        else:
            cftime.num2date(0.0, units, cal)
    except Exception as e:  # noqa: BLE001 - cftime raises ValueError/TypeError for bad units or calendars
        raise FlowError(f"{where}: variable {name!r}: time units {units!r} (calendar {cal!r}) are not "
                        f"'<seconds|minutes|hours|days> since <date>' ({e})") from None
    return out


def iso(seconds: float, calendar: str = "standard") -> str:
    """ISO time of seconds since 1970 in ``calendar`` ('' when it cannot be formatted)."""
    try:
        import cftime

        return cftime.num2date(float(seconds), EPOCH, calendar or "standard",
                               only_use_cftime_datetimes=True).isoformat()
    except Exception:  # noqa: BLE001 - informational only
        return ""


def parse_when(value, calendar: str = "standard") -> float:
    """Seconds since 1970 of a user's time bound: an ISO string, a datetime, or a number of seconds since 1970."""
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    import cftime
    import pandas as pd

    try:
        ts = pd.Timestamp(value)
    except Exception:  # noqa: BLE001 - pandas raises several types for an unparsable date
        raise FlowError(f"time bound {value!r} is not a date (use ISO, e.g. '2024-10-30T00:00')") from None
    if ts.tzinfo is not None:
        ts = ts.tz_convert(None)
    d = cftime.datetime(ts.year, ts.month, ts.day, ts.hour, ts.minute, ts.second, ts.microsecond,
                        calendar=calendar or "standard")
    return float(cftime.date2num(d, EPOCH, calendar or "standard"))


def time_units(var) -> tuple[str, str]:
    """(units, calendar) of a time variable, looking in attrs and in xarray's encoding."""
    units = attr(var, "units") or str(var.encoding.get("units", "") or "")
    cal = attr(var, "calendar") or str(var.encoding.get("calendar", "") or "") or "standard"
    return units, cal


def recover_missing(t: np.ndarray, where: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(times with missing values recovered, indices of frames to keep)."""
    bad = ~np.isfinite(t)
    keep = np.arange(len(t))
    if not bad.any():
        return t, keep
    frames = np.flatnonzero(bad).tolist()
    good = np.flatnonzero(~bad)
    if len(good) == 0:
        raise FlowError(f"{where}: variable {name!r}: every time value is missing (fill value / NaT)")
    if len(good) >= 2:
        step = (t[good[-1]] - t[good[0]]) / (good[-1] - good[0])
        pred = t[good[0]] + step * (good - good[0])
        if step > 0 and np.all(np.abs(t[good] - pred) <= 0.01 * step):
            t = t.copy()
            t[bad] = t[good[0]] + step * (np.flatnonzero(bad) - good[0])
            warn(f"{where}: variable {name!r}: frames {frames} have no time (fill value / NaT); recovered from "
                 f"the regular {step:g} s spacing of the others")
            return t, keep
    warn(f"{where}: variable {name!r}: frames {frames} have no time (fill value / NaT) and the other times are "
         "not regular; those frames are dropped")
    return t[good], good


def check_increasing(t: np.ndarray, where: str, name: str, labels=None) -> None:
    """Refuse times that go back or repeat, naming the frames (and their files when ``labels`` says)."""
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if len(bad) == 0:
        return
    i = int(bad[0])
    what = "repeats" if d[i] == 0 else "goes back"
    src = f" (files {labels[i]} and {labels[i + 1]})" if labels is not None and labels[i] != labels[i + 1] else ""
    raise FlowError(f"{where}: variable {name!r}: time {what} at frames {i} -> {i + 1}{src}: "
                    f"{iso(t[i])} then {iso(t[i + 1])}; {len(bad)} such step(s). Times must increase strictly "
                    "(sort, de-duplicate or drop the overlapping files first)")
