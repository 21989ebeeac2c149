"""One mission, step by step, as the thrusters node runs it (pure numpy, batched).

``MissionStepper`` composes the cores (``vessel.step``, ``sanitize_thrust``,
``step_energy``, and ``episode.classify`` -- the single termination rule) into
the per-step protocol both the ROS node and a batched env can drive:

1. ``observe(flow_u, flow_v)``: the TRUE flow at the current pose p_k arrives;
   the episode is classified with :func:`khalasi_thrusters.classify` at
   (p_k, flow(p_k), k steps): reached > left_domain > collided (NaN flow =
   no water) > timed_out > running.  The flow is kept for the integration.
2. ``step(thrust_left, thrust_right)`` (only if still running): the command
   is sanitised (NaN/inf -> 0, clipped to [-T/2, T]; each command with a fixed
   element is counted in ``bad_commands``), the vessel is integrated over
   ``dt`` with the flow observed at p_k, energy is accounted, k -> k + 1.

Classifying on ``observe`` rather than at the end of ``step`` is what lets
the ROS graph use the same rule: the flow at p_{k+1} only exists once the
odometry for p_{k+1} has been published and the flow node has answered.  The
env equivalent is ``step(...)`` then ``observe(flow at p_{k+1})``, exactly the
order of ``NavigationCore.step``.  At k = 0 the start pose is classified too
(a dry or out-of-domain start ends the episode before any step).

Vessels that are no longer running are frozen (not integrated, no energy)
until ``reset``.  Everything is float64 arrays of shape (B,).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .energy import step_energy
from .episode import RUNNING, STATUS_NAMES, classify
from .vessel import VesselParams, VesselState, sanitize_thrust
from .vessel import step as vessel_step


@dataclass(frozen=True)
class MissionConfig:
    """The rules of a mission (SI)."""

    dt: float = 0.5                  # s per control step
    max_steps: int = 1500            # steps before timed_out
    goal_radius: float = 5.0         # m
    bounds: tuple[float, float, float, float] = (0.0, 300.0, 0.0, 100.0)  # x_min, x_max, y_min, y_max (m)
    vessel: VesselParams = field(default_factory=VesselParams)

    def __post_init__(self):
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise ValueError(f"MissionConfig.dt must be > 0, got {self.dt}")
        if int(self.max_steps) != self.max_steps or self.max_steps < 1:
            raise ValueError(f"MissionConfig.max_steps must be an integer >= 1, got {self.max_steps}")
        if not self.goal_radius > 0:
            raise ValueError(f"MissionConfig.goal_radius must be > 0, got {self.goal_radius}")
        b = tuple(float(v) for v in self.bounds)
        if len(b) != 4 or not (b[0] < b[1] and b[2] < b[3]) or not np.all(np.isfinite(b)):
            raise ValueError(f"MissionConfig.bounds must be finite (x_min < x_max, y_min < y_max), got {self.bounds}")


class MissionStepper:
    """B missions stepped together (see module docstring)."""

    def __init__(self, config: MissionConfig = MissionConfig(), n: int = 1):
        self.cfg = config
        self.n = int(n)
        z = np.zeros(self.n)
        self.state = VesselState.at(z, z, z)
        self.goal = np.zeros((self.n, 2))
        self.steps = np.zeros(self.n, dtype=np.int64)
        self.status = np.full(self.n, RUNNING, dtype=np.int64)
        self.flow = np.zeros((self.n, 2))                 # true flow at the current pose
        self.thrust_impulse = z.copy()                    # cumulative, N s
        self.electrical = z.copy()                        # cumulative, J
        self.step_thrust_impulse = z.copy()               # last integrated step, N s
        self.step_electrical = z.copy()                   # last integrated step, J
        self.bad_commands = np.zeros(self.n, dtype=np.int64)
        self.last_thrust = np.zeros((self.n, 2))          # sanitised, N
        self._observed = np.zeros(self.n, dtype=bool)

    # ------------------------------------------------------------------ control
    def _idx(self, idx):
        return np.arange(self.n) if idx is None else np.atleast_1d(np.asarray(idx, dtype=np.int64))

    def reset(self, start, goal, yaw=0.0, idx=None) -> None:
        """Start missions at ``start`` (x, y) heading ``yaw`` towards ``goal`` (x, y).

        ``start``/``goal`` are (2,) or (len(idx), 2); ``idx`` selects slots (all by default).
        """
        idx = self._idx(idx)
        start = np.broadcast_to(np.asarray(start, dtype=np.float64), (len(idx), 2))
        goal = np.broadcast_to(np.asarray(goal, dtype=np.float64), (len(idx), 2))
        yaw = np.broadcast_to(np.asarray(yaw, dtype=np.float64), (len(idx),))
        if not (np.all(np.isfinite(start)) and np.all(np.isfinite(goal)) and np.all(np.isfinite(yaw))):
            raise ValueError("MissionStepper.reset: start, goal and yaw must be finite")
        self.state.x[idx] = start[:, 0]
        self.state.y[idx] = start[:, 1]
        self.state.yaw[idx] = (yaw + np.pi) % (2 * np.pi) - np.pi
        self.state.surge[idx] = 0.0
        self.state.yaw_rate[idx] = 0.0
        self.goal[idx] = goal
        self.steps[idx] = 0
        self.status[idx] = RUNNING
        self.flow[idx] = 0.0
        for a in (self.thrust_impulse, self.electrical, self.step_thrust_impulse, self.step_electrical):
            a[idx] = 0.0
        self.bad_commands[idx] = 0
        self.last_thrust[idx] = 0.0
        self._observed[idx] = False

    def continue_to(self, goal, idx=None) -> None:
        """Start new missions towards ``goal`` from where the vessels are, moving as they move.

        A real boat's next goal: pose, surge and yaw rate carry over; the step count, energy and
        status start again as in :meth:`reset`.
        """
        idx = self._idx(idx)
        s = self.state
        surge, yaw_rate = s.surge[idx].copy(), s.yaw_rate[idx].copy()
        self.reset(np.stack([s.x[idx], s.y[idx]], axis=-1), goal, s.yaw[idx].copy(), idx)
        s.surge[idx] = surge
        s.yaw_rate[idx] = yaw_rate

    def observe(self, flow_u, flow_v) -> np.ndarray:
        """Take the true flow at the current poses and classify; returns status codes (B,).

        Finished slots keep their final status (their flow is ignored).
        """
        u = np.broadcast_to(np.asarray(flow_u, dtype=np.float64), (self.n,))
        v = np.broadcast_to(np.asarray(flow_v, dtype=np.float64), (self.n,))
        run = self.status == RUNNING
        new = classify(self.state.x, self.state.y, self.goal[:, 0], self.goal[:, 1], self.cfg.goal_radius,
                       self.cfg.bounds, u, v, self.steps, self.cfg.max_steps)
        self.status = np.where(run, new, self.status)
        self.flow[run, 0] = u[run]
        self.flow[run, 1] = v[run]
        self._observed |= run
        return self.status.copy()

    def step(self, thrust_left, thrust_right) -> np.ndarray:
        """Integrate every running slot one step with its command (N); returns the running mask.

        Raises RuntimeError if a running slot was not ``observe``d since its last step.
        """
        run = self.status == RUNNING
        if np.any(run & ~self._observed):
            raise RuntimeError("MissionStepper.step: observe(flow) the current pose before stepping")
        raw = np.stack([np.broadcast_to(np.asarray(thrust_left, dtype=np.float64), (self.n,)),
                        np.broadcast_to(np.asarray(thrust_right, dtype=np.float64), (self.n,))], axis=-1)
        thrust, _ = sanitize_thrust(raw, self.cfg.vessel)
        fixed = np.any(~(thrust == raw), axis=-1)        # NaN/inf zeroed or value clipped
        self.bad_commands += (fixed & run)
        if not run.any():
            return run
        new = vessel_step(self.state, thrust[:, 0], thrust[:, 1], self.flow[:, 0], self.flow[:, 1],
                          self.cfg.dt, self.cfg.vessel)
        imp, el = step_energy(thrust[:, 0], thrust[:, 1], self.cfg.dt, self.cfg.vessel)
        for name in ("x", "y", "yaw", "surge", "yaw_rate"):
            getattr(self.state, name)[run] = getattr(new, name)[run]
        self.step_thrust_impulse = np.where(run, imp, self.step_thrust_impulse)
        self.step_electrical = np.where(run, el, self.step_electrical)
        self.thrust_impulse = self.thrust_impulse + np.where(run, imp, 0.0)
        self.electrical = self.electrical + np.where(run, el, 0.0)
        self.last_thrust[run] = thrust[run]
        self.steps += run
        self._observed &= ~run
        return run

    # ------------------------------------------------------------------ queries
    @property
    def distance_to_goal(self) -> np.ndarray:
        return np.hypot(self.state.x - self.goal[:, 0], self.state.y - self.goal[:, 1])

    def status_name(self, i: int = 0) -> str:
        return STATUS_NAMES[int(self.status[i])]

    def summary(self, i: int = 0) -> dict:
        """Plain-Python view of slot i (for logs, the node's messages and tests)."""
        return {"status": self.status_name(i), "steps": int(self.steps[i]), "x": float(self.state.x[i]),
                "y": float(self.state.y[i]), "yaw": float(self.state.yaw[i]), "surge": float(self.state.surge[i]),
                "yaw_rate": float(self.state.yaw_rate[i]), "distance_to_goal": float(self.distance_to_goal[i]),
                "thrust_impulse": float(self.thrust_impulse[i]), "electrical": float(self.electrical[i]),
                "step_thrust_impulse": float(self.step_thrust_impulse[i]),
                "step_electrical": float(self.step_electrical[i]), "bad_commands": int(self.bad_commands[i])}
