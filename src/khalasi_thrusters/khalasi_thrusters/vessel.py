"""The vessel: a point mass with heading, two unequal thrusters, and the flow.

Model (SI, REP-103: x east, y north, yaw 0 = east, counter-clockwise positive)
------------------------------------------------------------------------------
Thrusters: left and right thrust ``T_l, T_r`` in [-T/2, T] N (reverse is half as
strong), mounted ``arm`` metres either side of the centreline.  Surge speed ``s``
(m/s, along the heading) and yaw rate ``r`` (rad/s) obey linear-damped dynamics

    m   ds/dt = (T_l + T_r)          - c_s s
    I_z dr/dt = arm (T_r - T_l)      - c_r r

so for thrust held over a control step (zero-order hold) they relax
exponentially to the steady values

    s_ss = (T_l + T_r) / c_s          r_ss = arm (T_r - T_l) / c_r

with time constants ``m / c_s`` and ``I_z / c_r``; the step integrates these
exactly.  The velocity over ground is the propulsion-induced velocity
``u = s (cos yaw, sin yaw)`` plus the local flow ``v(p, t)`` (the boat does not
disturb the flow); the position advances by the exact surge distance along the
mid-step heading plus ``v(p_t, t) dt``.  The flow is taken at the start of the
step, the value the flow sensor node publishes for the odometry pose, so the ROS
graph and the env integrate identically.

``kinematic=True`` is the limit of zero inertia: ``s = s_ss`` and ``r = r_ss``
immediately (speed proportional to the thrust sum, turn rate to the difference).

Defaults: T = 10 N, c_s = 16.7 N s/m so that full thrust on both sides gives
``2 T / c_s`` = 1.2 m/s, 1.5 x the 0.8 m/s design peak current (the cylinder
wakes peak at 0.67-0.8 m/s): the boat can always make way against the
strongest current.  m = 25 kg (surge time constant 1.5 s), arm = 0.25 m,
I_z = 2 kg m^2, c_r = 5 N m s (yaw time constant 0.4 s); equal and opposite
thrust +-T/2 turns in place at ``arm T / c_r`` = 0.5 rad/s.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

ACTION_MAPS = ("duty", "paper_affine")


@dataclass(frozen=True)
class VesselParams:
    """Every vessel and thruster constant, in SI."""

    max_thrust: float = 10.0          # T, N, forward limit per thruster (reverse is T/2)
    mass: float = 25.0                # kg
    surge_damping: float = 50.0 / 3.0  # c_s, N s / m
    arm: float = 0.25                 # m, thruster offset from the centreline
    yaw_inertia: float = 2.0          # I_z, kg m^2
    yaw_damping: float = 5.0          # c_r, N m s / rad
    kinematic: bool = False           # zero-inertia limit
    action_map: str = "duty"          # see action_to_thrust
    battery_voltage: float = 12.0     # V_in, V (electrical energy estimate)
    motor_resistance: float = 2.4     # ohm: V_in^2 / R = 60 W per motor at full duty

    def __post_init__(self):
        if self.action_map not in ACTION_MAPS:
            raise ValueError(f"action_map must be one of {ACTION_MAPS}, got {self.action_map!r}")
        for name in ("max_thrust", "mass", "surge_damping", "arm", "yaw_inertia", "yaw_damping",
                     "battery_voltage", "motor_resistance"):
            if not getattr(self, name) > 0:
                raise ValueError(f"VesselParams.{name} must be > 0, got {getattr(self, name)}")

    @property
    def max_speed(self) -> float:
        """Steady surge speed at full forward thrust on both thrusters (m/s)."""
        return 2 * self.max_thrust / self.surge_damping

    @property
    def turn_rate_in_place(self) -> float:
        """Steady yaw rate (rad/s) for T_r = +T/2, T_l = -T/2 (no surge)."""
        return self.arm * self.max_thrust / self.yaw_damping

    def as_dict(self) -> dict:
        return asdict(self)


def thrust_for_peak_speed(peak_flow_speed: float, margin: float = 1.5,
                          params: VesselParams = VesselParams()) -> float:
    """The max thrust T at which full thrust outruns ``margin`` x the peak current."""
    return margin * peak_flow_speed * params.surge_damping / 2


def action_to_thrust(action, params: VesselParams = VesselParams()) -> np.ndarray:
    """Map policy actions a in [-1, 1]^2 (..., [left, right]) to thrust in [-T/2, T] N.

    ``duty`` (default): the action is the motor's signed duty cycle, thrust
    ``T a`` forward and ``T/2 a`` in reverse, so zero action is zero thrust and
    the thrust penalty sees the thrust spent.  ``paper_affine``: the paper's
    linear map ``T/4 + 3T/4 a`` (a = 0 gives T/4).  NaN actions give zero thrust;
    out-of-range actions are clipped (count them with :func:`sanitize_action`).
    """
    a = np.clip(np.nan_to_num(np.asarray(action, dtype=np.float64), nan=0.0), -1.0, 1.0)
    T = params.max_thrust
    if params.action_map == "duty":
        return np.where(a >= 0, T * a, 0.5 * T * a)
    return 0.25 * T + 0.75 * T * a


def thrust_to_duty(thrust, params: VesselParams = VesselParams()) -> np.ndarray:
    """Signed motor duty (PWM fraction in [-1, 1]) that produces ``thrust``."""
    f = np.asarray(thrust, dtype=np.float64)
    T = params.max_thrust
    return np.where(f >= 0, f / T, f / (0.5 * T))


def sanitize_thrust(thrust, params: VesselParams = VesselParams()):
    """Clip thrust into [-T/2, T], zero NaN/inf. Returns (thrust, n_fixed)."""
    f = np.asarray(thrust, dtype=np.float64)
    bad = ~np.isfinite(f)
    T = params.max_thrust
    out_of_range = (~bad) & ((f > T) | (f < -0.5 * T))
    f = np.where(bad, 0.0, np.clip(f, -0.5 * T, T))
    return f, int(bad.sum() + out_of_range.sum())


@dataclass
class VesselState:
    """Batched vessel state: each field is a float64 array of shape (B,)."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    surge: np.ndarray
    yaw_rate: np.ndarray

    @classmethod
    def at(cls, x, y, yaw, surge=0.0, yaw_rate=0.0) -> "VesselState":
        x = np.atleast_1d(np.asarray(x, dtype=np.float64)).copy()
        bc = lambda v: np.broadcast_to(np.asarray(v, dtype=np.float64), x.shape).copy()
        return cls(x, bc(y), bc(yaw), bc(surge), bc(yaw_rate))

    def copy(self) -> "VesselState":
        return VesselState(self.x.copy(), self.y.copy(), self.yaw.copy(), self.surge.copy(), self.yaw_rate.copy())

    def propulsion_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """World-frame velocity induced by the thrusters (u in the paper)."""
        return self.surge * np.cos(self.yaw), self.surge * np.sin(self.yaw)


def wrap_angle(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _relax(x0, x_ss, tau, dt):
    """Exact first-order relaxation: value at dt and its integral over [0, dt]."""
    e = np.exp(-dt / tau)
    value = x_ss + (x0 - x_ss) * e
    integral = x_ss * dt + (x0 - x_ss) * tau * (1 - e)
    return value, integral


def step(state: VesselState, thrust_left, thrust_right, flow_u, flow_v, dt: float,
         params: VesselParams = VesselParams()) -> VesselState:
    """Advance the vessel one control step of ``dt`` seconds (pure, batched).

    ``thrust_*`` are in N and must already be sanitised; ``flow_u, flow_v`` are
    the true flow (m/s) at the vessel's position at the step's start.
    """
    Tl = np.asarray(thrust_left, dtype=np.float64)
    Tr = np.asarray(thrust_right, dtype=np.float64)
    s_ss = (Tl + Tr) / params.surge_damping
    r_ss = params.arm * (Tr - Tl) / params.yaw_damping
    if params.kinematic:
        surge = np.broadcast_to(s_ss, state.x.shape).astype(np.float64)
        yaw_rate = np.broadcast_to(r_ss, state.x.shape).astype(np.float64)
        dist = surge * dt
        dyaw = yaw_rate * dt
        yaw_mid = state.yaw + 0.5 * dyaw
    else:
        tau_s = params.mass / params.surge_damping
        tau_r = params.yaw_inertia / params.yaw_damping
        surge, dist = _relax(state.surge, s_ss, tau_s, dt)
        yaw_rate, dyaw = _relax(state.yaw_rate, r_ss, tau_r, dt)
        _, dyaw_half = _relax(state.yaw_rate, r_ss, tau_r, 0.5 * dt)
        yaw_mid = state.yaw + dyaw_half
    x = state.x + dist * np.cos(yaw_mid) + np.asarray(flow_u) * dt
    y = state.y + dist * np.sin(yaw_mid) + np.asarray(flow_v) * dt
    return VesselState(x, y, wrap_angle(state.yaw + dyaw), surge, yaw_rate)
