"""Small analytic flows for fast tests (user-defined flows, as a user would write them)."""
import numpy as np


class UniformFlow:
    """A uniform current over a box: the simplest user-defined flow."""

    def __init__(self, u=0.3, v=0.0, bounds=(0.0, 300.0, 0.0, 100.0)):
        self.u, self.v = u, v
        self.bounds = bounds

    def velocity(self, x, y, t):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        shape = np.broadcast_shapes(x.shape, y.shape, np.shape(t))
        return np.full(shape, self.u), np.full(shape, self.v)


class VortexStreet:
    """A travelling array of Gaussian vortices over a uniform stream, with a dry disc."""

    def __init__(self, bounds=(0.0, 300.0, 0.0, 100.0), speed=0.5, strength=0.3, period=250.0):
        self.bounds = bounds
        self.speed, self.strength = speed, strength
        self.phase_period = period
        self.peak_speed = speed + strength

    def velocity(self, x, y, t):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        xs = (x - self.speed * 0.8 * np.asarray(t)) % 60.0 - 30.0
        ys = y - 50.0 + 10 * np.sign(xs)
        r2 = xs ** 2 + ys ** 2
        g = self.strength * np.exp(-r2 / 200.0) * np.sign(xs)
        u = self.speed - g * ys / 10.0
        v = g * xs / 10.0
        dry = (x - 60.0) ** 2 + (y - 50.0) ** 2 < 25.0
        x0, x1, y0, y1 = self.bounds
        out = ~((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
        u = np.where(dry | out, np.nan, u)
        v = np.where(dry | out, np.nan, v)
        return u, v


class Headland(UniformFlow):
    """A uniform current with a dry rectangle ``box`` (x0, x1, y0, y1), charted: a coast with a corner."""

    def __init__(self, u=0.0, v=0.0, box=(90.0, 110.0, 0.0, 62.0), bounds=(0.0, 200.0, 0.0, 100.0)):
        super().__init__(u, v, bounds)
        self.box = box

    def water(self, x, y):
        x0, x1, y0, y1 = self.box
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return ~((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))

    def velocity(self, x, y, t):
        u, v = super().velocity(x, y, t)
        dry = ~np.broadcast_to(self.water(x, y), u.shape)
        return np.where(dry, np.nan, u), np.where(dry, np.nan, v)
