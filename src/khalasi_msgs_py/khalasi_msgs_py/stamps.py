"""Stamps: builtin_interfaces/Time <-> integer nanoseconds / float seconds.

Nodes compare stamps in integer nanoseconds (:func:`stamp_ns`), never as
floats, so a stamp that went over the wire matches the one computed locally.
"""
from __future__ import annotations

import math
from typing import Union

from builtin_interfaces.msg import Time

from .topics import ContractError

NS_PER_S = 1_000_000_000
_MAX_SEC = 2**31 - 1

Stamp = Union[float, int, Time]


def time_from_ns(ns: int) -> Time:
    """builtin_interfaces/Time for an integer number of nanoseconds (>= 0)."""
    ns = int(ns)
    if ns < 0 or ns // NS_PER_S > _MAX_SEC:
        raise ContractError(f"time {ns} ns is outside builtin_interfaces/Time's range")
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def ns_from_time(t: Time) -> int:
    """Integer nanoseconds of a Time (exact; use it to compare stamps).

    Stamps are simulation time from 0 (or wall time since 1970): a negative
    ``sec`` is a ContractError, as is a ``nanosec`` outside [0, 1e9).
    """
    if not (0 <= t.nanosec < NS_PER_S):
        raise ContractError(f"Time.nanosec must be in [0, 1e9), got {t.nanosec}")
    if t.sec < 0:
        raise ContractError(f"Time.sec must be >= 0 (stamps are never before time 0), got {t.sec}")
    return int(t.sec) * NS_PER_S + int(t.nanosec)


def time_from_seconds(t: float) -> Time:
    """Float seconds -> Time, rounded to the nearest nanosecond.

    Exact for every multiple of 0.5 s (and any time whose fractional part is a
    whole number of nanoseconds representable in float64), so
    ``seconds_from_time(time_from_seconds(k * 0.5)) == k * 0.5``.
    """
    t = float(t)
    if not math.isfinite(t) or t < 0:
        raise ContractError(f"time must be finite and >= 0 s, got {t}")
    sec = math.floor(t)
    nsec = round((t - sec) * NS_PER_S)
    if nsec >= NS_PER_S:
        sec, nsec = sec + 1, nsec - NS_PER_S
    if sec > _MAX_SEC:
        raise ContractError(f"time {t} s is outside builtin_interfaces/Time's range")
    return Time(sec=int(sec), nanosec=int(nsec))


def seconds_from_time(t: Time) -> float:
    """Time -> float seconds (``sec + nanosec / 1e9``, exact for half seconds)."""
    ns_from_time(t)  # validates nanosec
    return t.sec + t.nanosec / NS_PER_S


def step_time(k: int, dt: float) -> Time:
    """The stamp of control step ``k``: ``t_k = k * dt`` computed in integer ns."""
    dt_ns = round(float(dt) * NS_PER_S)
    if dt_ns <= 0 or k < 0:
        raise ContractError(f"step_time needs k >= 0 and dt > 0, got k={k}, dt={dt}")
    return time_from_ns(int(k) * dt_ns)


def as_time(stamp: Stamp) -> Time:
    """Accept a Time message or float seconds."""
    if isinstance(stamp, Time):
        ns_from_time(stamp)
        return Time(sec=stamp.sec, nanosec=stamp.nanosec)
    return time_from_seconds(stamp)


def stamp_ns(msg) -> int:
    """Integer-nanosecond stamp of any message with a header."""
    return ns_from_time(msg.header.stamp)
