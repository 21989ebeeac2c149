"""Tiny user-defined flows for node tests (loaded as ``flow_fixtures:NAME``).

Only ``bounds`` and ``velocity(x, y, t)``: the flow interface a user's own
object needs.
"""
import numpy as np


class DiscFlow:
    """0.3 m/s eastward plus a time ripple, with a solid disc (no water) at (50, 50), r = 10 m."""

    bounds = (0.0, 100.0, 0.0, 100.0)

    def velocity(self, x, y, t):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        u = 0.3 + 0.05 * np.sin(0.1 * y + 0.01 * np.asarray(t))
        v = 0.02 * np.cos(0.1 * x) + 0 * y
        dry = (np.hypot(x - 50.0, y - 50.0) < 10.0) | (x < 0) | (x > 100) | (y < 0) | (y > 100)
        return np.where(dry, np.nan, u), np.where(dry, np.nan, v)


class FragileFlow(DiscFlow):
    """Raises for x > 90 m, like a buggy user flow would."""

    def velocity(self, x, y, t):
        if np.any(np.asarray(x) > 90.0):
            raise RuntimeError("fragile flow broke")
        return super().velocity(x, y, t)


def make_disc():
    return DiscFlow()
