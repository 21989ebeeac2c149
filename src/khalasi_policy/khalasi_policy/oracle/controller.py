"""The oracle's greedy policy rolled out in the env (:class:`OracleController`)."""
from __future__ import annotations

import numpy as np

from ..planning.tracker import active_slots, track_water_velocity
from .config import OracleConfig
from .solve import OracleSolution, oracle_value


class OracleController:
    """Rolls the oracle's greedy policy out in the env (full knowledge of the future flow).

    ``reset(core, idx)`` solves one dynamic programme per episode (its seconds
    are in ``solve_seconds``, its lower-bound value in ``values``); ``act``
    picks the water velocity minimising ``c_s s tau + V(next, t + margin + tau)``
    and tracks it with :func:`track_water_velocity`.
    """

    name = "oracle"

    def __init__(self, config: OracleConfig = OracleConfig(), heading_gain: float = 1.0):
        self.config = config
        self.heading_gain = heading_gain
        self.solutions: list[OracleSolution] = []
        self.values: list[float] = []
        self.solve_seconds: list[float] = []
        self.core = None

    def reset(self, core, idx=None):
        self.core = core
        self.params = core.cfg.vessel
        horizon = core.cfg.max_steps * core.cfg.dt
        self.solutions, self.values, self.solve_seconds = [], [], []
        for i in range(core.n):
            flow = core.flows[core.flow_index[i]]
            val, sol = oracle_value(flow, core.start[i], core.goal[i], float(core.t0[i]), horizon, self.config,
                                    self.params, core.cfg.goal_radius)
            self.solutions.append(sol)
            self.values.append(val)
            self.solve_seconds.append(sol.seconds)
        self.margin = self.config.rollout_margin * horizon
        self._done = np.zeros(core.n, dtype=bool)

    def act(self, obs, deterministic: bool = True):
        if self.core is None:
            raise RuntimeError("OracleController needs reset(core, idx) first (use it through evaluate_controller())")
        core = self.core
        ux = np.zeros(core.n)
        uy = np.zeros(core.n)
        active = active_slots(core, self._done)
        t = core.time()
        w = np.nan_to_num(core.flow_true)
        for i in np.flatnonzero(active):
            u, _ = self.solutions[i].best_water_velocity(core.state.x[i], core.state.y[i], t[i], w[i],
                                                         time_offset=self.margin)
            ux[i], uy[i] = u
        return track_water_velocity(core.state, ux, uy, self.params, self.heading_gain).astype(np.float32)
