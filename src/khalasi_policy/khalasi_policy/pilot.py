"""What the policy node computes, without ROS: the inputs of one stamp -> thrust in N.

The observation is built by exactly the env's functions
(:meth:`khalasi_policy.env.NavigationCore.observe`): the GPR mean and std grids
as (1, 2, N, N) float64 arrays (rows y ascending, columns x ascending),
``prior_std`` = the GPR's signal std (``env_config.gpr.signal_std``), the
gradients from :func:`~khalasi_policy.observation.grid_gradients` at the
configured resolution, the odometry of the same stamp and the goal, and the
measured flow of the same stamp; then ``act(obs, deterministic=True)`` ->
:func:`khalasi_thrusters.action_to_thrust` and ``sanitize_thrust`` with the
vessel of the policy's env config, as ``NavigationCore.step`` does.

The only difference from the env is the wire: the grid travels as float32
(``32FC4``), so the node's grid is the env's rounded to float32 (the env
casts the observation to float32 anyway; gradients and the normalised grid
can differ in the last bit).  A reference controller that reads only the
state vector (go-to-goal, drift) therefore behaves bit-identically.

A policy trained with the chart (``observation.chart``) reads it from the
``map`` topic (a :class:`khalasi_flow_sim.Chart`), sampled at the grid's cell
centres; without a map, all is water.  The env reads the same raster of its
flow (``Chart.of_flow`` at ``EnvConfig.chart_resolution``), so both see the
same shore; with ``observation.route_clearance`` both steer at the same chart
route's waypoint (:mod:`khalasi_policy.planning.chart_route`).  A policy trained
with the time left (``observation.time_left``) gets ``1 - (t - t_goal) /
deadline``, t_goal the stamp of the goal being flown (the thrusters node
stamps it with the episode's start) and ``deadline`` the policy's step budget
(``max_steps * dt``) unless the node's ``deadline_s`` sets another; without a
goal stamp, 1.

A measured-flow sample that the sensor dropped (``flow/measured`` allows
dropouts) is replaced by the reconstruction at the vessel: the mean of the
grid's 2 x 2 centre cells.  The simulated sensor drops nothing by default.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from khalasi_thrusters import action_to_thrust, sanitize_thrust

from .controllers import DriftController, GoToGoalController, deadline_kwargs
from .env import EnvConfig
from .observation import build_observation, centre_flow, grid_gradients
from .planning.chart_route import ChartRoute

REFERENCE_CONTROLLERS = {"go_to_goal": GoToGoalController, "drift": DriftController}


class InputError(ValueError):
    """The inputs of a stamp cannot make the policy's observation (the message says why)."""


@dataclass(frozen=True)
class StepInputs:
    """Everything one control step needs, as decoded from the contract messages."""

    stamp_ns: int
    mean: np.ndarray            # (H, W, 2) m/s, rows y ascending, columns x ascending
    std: np.ndarray             # (H, W, 2) m/s
    origin: tuple               # lower-left corner of cell (0, 0), m
    resolution: float           # m
    x: float
    y: float
    yaw: float
    surge: float
    yaw_rate: float
    goal: tuple                 # (x, y) m
    flow: tuple | None          # measured (u, v) m/s at the stamp; None = dropped
    goal_stamp_ns: int | None = None   # when the goal being flown was set (the time left counts from it)


def load_controller(spec: str = "khalasi"):
    """(controller, env_config, label) for a shipped policy name, a policy file or a reference controller."""
    if spec in REFERENCE_CONTROLLERS:
        return REFERENCE_CONTROLLERS[spec](), EnvConfig(), spec
    from .policy import load_policy

    pol = load_policy(spec)
    return pol, pol.env_config, f"{pol.name} ({getattr(pol, 'path', spec)})"


class Pilot:
    """Observation -> action -> thrust, for one vessel (see module docstring)."""

    def __init__(self, controller, env_config: EnvConfig = EnvConfig(), centre_tolerance: float = 0.01,
                 deadline_s: float | None = None):
        self.controller = controller
        self.cfg = env_config
        self.chart = None            # khalasi_flow_sim.Chart from the ``map`` topic; None = all water
        self._route = None           # (chart, ChartRoute) of the last chart routed on (observation.route_clearance)
        self.deadline_s = float(deadline_s) if deadline_s else env_config.max_steps * env_config.dt
        self._act_kwargs = deadline_kwargs(controller, self.deadline_s)   # a Policy's shield flies to it
        self.centre_tolerance = float(centre_tolerance)
        self.prior_std = np.asarray(env_config.gpr.signal_std, dtype=np.float64)
        self.grid_size = int(env_config.gpr.grid_size)
        self.resolution = float(env_config.gpr.resolution)

    def check(self, inp: StepInputs) -> None:
        """Raise :class:`InputError` unless the grid is the one the policy was trained on, around the vessel."""
        n = self.grid_size
        shape = tuple(np.shape(inp.mean))
        if shape != (n, n, 2) or tuple(np.shape(inp.std)) != (n, n, 2):
            raise InputError(f"reconstruction grid is {shape[:2]} cells, the policy needs {n} x {n} "
                             f"(gpr.grid_size {n}, extent {self.cfg.gpr.extent} m): configure the GPR node "
                             f"with grid_size {n} and extent {self.cfg.gpr.extent}")
        if (inp.resolution is None
                or abs(float(inp.resolution) - float(np.float32(self.resolution))) > 1e-6 * self.resolution):
            raise InputError(f"reconstruction resolution {inp.resolution} m, the policy needs {self.resolution} m "
                             f"(extent {self.cfg.gpr.extent} m / {n} cells)")
        cx = inp.origin[0] + 0.5 * n * float(inp.resolution)
        cy = inp.origin[1] + 0.5 * n * float(inp.resolution)
        off = float(np.hypot(cx - inp.x, cy - inp.y))
        if not off <= self.centre_tolerance:
            raise InputError(f"reconstruction centred at ({cx:.3f}, {cy:.3f}), {off:.3f} m from the vessel "
                             f"({inp.x:.3f}, {inp.y:.3f}); the policy needs a vessel-centred grid")
        vals = (inp.x, inp.y, inp.yaw, inp.surge, inp.yaw_rate, *inp.goal)
        if not np.all(np.isfinite(vals)):
            raise InputError(f"non-finite odometry or goal {vals}")
        if inp.flow is not None and not np.all(np.isfinite(inp.flow)):
            raise InputError(f"non-finite measured flow {inp.flow}")

    def flow_at_vessel(self, inp: StepInputs) -> tuple[float, float]:
        """Measured flow, or (dropped sample) the reconstruction's 2 x 2 centre cells."""
        if inp.flow is not None:
            return float(inp.flow[0]), float(inp.flow[1])
        u, v = centre_flow(np.asarray(inp.mean, dtype=np.float64).transpose(2, 0, 1)[None])[0]
        return float(u), float(v)

    def observation(self, inp: StepInputs) -> dict:
        self.check(inp)
        mean = np.asarray(inp.mean, dtype=np.float64).transpose(2, 0, 1)[None]
        std = np.asarray(inp.std, dtype=np.float64).transpose(2, 0, 1)[None]
        grads = grid_gradients(mean, self.resolution)
        u, v = self.flow_at_vessel(inp)
        a = lambda val: np.array([float(val)], dtype=np.float64)
        gx, gy, remaining = self.route_plan(inp)
        return build_observation(self.cfg.observation, mean=mean, std=std, prior_std=self.prior_std,
                                 water=self.water(inp), time_left=a(self.time_left(inp)),
                                 gradients=grads, x=a(inp.x), y=a(inp.y), yaw=a(inp.yaw), surge=a(inp.surge),
                                 yaw_rate=a(inp.yaw_rate), goal_x=a(gx), goal_y=a(gy),
                                 flow_u=a(u), flow_v=a(v), route_remaining=a(remaining))

    def route_plan(self, inp: StepInputs) -> tuple[float, float, float]:
        """(steer point x, y, remaining length) m: the goal and the straight distance, or with
        ``observation.route_clearance`` and a chart the chart route's waypoint and length (the env's rule)."""
        ocfg = self.cfg.observation
        gx, gy = float(inp.goal[0]), float(inp.goal[1])
        if self.chart is None or not ocfg.route_clearance > 0:
            return gx, gy, float(np.hypot(gx - inp.x, gy - inp.y))
        if self._route is None or self._route[0] is not self.chart:     # a new map: plan on it
            self._route = (self.chart, ChartRoute(self.chart, ocfg.route_clearance, ocfg.route_cell))
        return self._route[1].plan(inp.x, inp.y, gx, gy, ocfg.route_lookahead)

    def water(self, inp: StepInputs):
        """Navigable water (1, N, N) at the grid's cell centres from the chart; None = no chart (all water)."""
        if self.chart is None or not self.cfg.observation.chart:
            return None
        centres = (np.arange(self.grid_size) + 0.5) * float(inp.resolution)
        X, Y = np.meshgrid(inp.origin[0] + centres, inp.origin[1] + centres)
        return self.chart.water_at(X, Y)[None]

    def time_left(self, inp: StepInputs) -> float:
        """Fraction of the deadline left since the goal's stamp (1 without one), clipped to [0, 1]."""
        if inp.goal_stamp_ns is None:
            return 1.0
        return float(np.clip(1.0 - (inp.stamp_ns - inp.goal_stamp_ns) / (self.deadline_s * 1e9), 0.0, 1.0))

    def act(self, obs: dict) -> np.ndarray:
        """Action (2,) in [-1, 1]: the controller's, NaN zeroed and clipped as the env does."""
        a = np.asarray(self.controller.act(obs, deterministic=True, **self._act_kwargs),
                       dtype=np.float64).reshape(-1, 2)[0]
        return np.clip(np.nan_to_num(a, nan=0.0), -1.0, 1.0)

    def thrust(self, inp: StepInputs) -> tuple[float, float, np.ndarray]:
        """(left N, right N, action) for one stamp's inputs; raises InputError on unusable inputs."""
        action = self.act(self.observation(inp))
        f = action_to_thrust(action, self.cfg.vessel)
        f, _ = sanitize_thrust(f, self.cfg.vessel)
        return float(f[0]), float(f[1]), action


__all__ = ["InputError", "Pilot", "REFERENCE_CONTROLLERS", "StepInputs", "load_controller"]
