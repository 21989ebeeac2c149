"""The navigation environment, composed of the shared cores.

One control step, exactly as the ROS graph runs it in lockstep:

1. at step k the vessel is at p_k, time t_k = t_0 + k dt; the flow sensor gives
   the measured (and the true) flow there; the GPR window takes the measurement
   and reconstructs the grid centred at p_k;
2. the observation (:mod:`khalasi_policy.observation`) goes to the policy, whose
   action maps to thrust (``khalasi_thrusters.action_to_thrust``);
3. ``khalasi_thrusters.step`` integrates the vessel with the true flow at p_k;
   energy is accounted (``step_energy``); the flow is sampled at p_{k+1};
   ``khalasi_thrusters.classify`` says whether the episode ended.

``NavigationCore`` steps B episodes at once with one batched GPR;
``NavigationEnv`` (gymnasium.Env) is B = 1 and ``VectorNavigationEnv`` the
batched form with auto-reset used for training.  An episode's randomness (start
phase t_0 in [0, phase_period), start, goal, initial heading) comes from its
own generator seeded at reset, so the same seed gives the same episode.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import gymnasium as gym
import numpy as np

from khalasi_flow_sim import Chart, check_flow, phase_period
from khalasi_gpr import BatchedFlowReconstructor, GPRConfig
from khalasi_thrusters import (RUNNING, REACHED, STATUS_NAMES, TIMED_OUT, VesselParams, VesselState,
                               action_to_thrust, classify, sanitize_thrust, step_energy)
from khalasi_thrusters import step as vessel_step

from .layouts import make_layout
from .observation import ObservationConfig, build_observation, centre_flow, grid_gradients
from .planning.chart_route import ChartRoute, route_plans
from .reward import TERMS, make_reward, reward_terms

# The policy's GPR grid: the map is smooth at its ~9.5 m length scale, so the
# shipped policy samples it at 4 m cells (16 x 16 over 64 m); the paper's 64 x 64
# is GPRConfig(grid_size=64) (config "paper").
POLICY_GPR = GPRConfig(grid_size=16, extent=64.0)


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an episode distribution besides the flow."""

    layout: str = "vertical"
    reward: str = "khalasi"
    dt: float = 0.5                     # s per control step
    max_steps: int = 1500
    goal_radius: float = 5.0            # m
    heading_noise: float = np.pi / 4    # initial heading = bearing to goal + U(-h, h)
    sensor_noise: float = 0.0           # m/s, std of Gaussian noise on the measured flow
    chart_resolution: float = 1.0       # m, cells of the chart raster (the flow sim's map_resolution)
    sensor_dropout: float = 0.0         # probability that a step's measurement is lost (the flow sim's dropout)
    gpr: GPRConfig = POLICY_GPR
    vessel: VesselParams = field(default_factory=VesselParams)
    observation: ObservationConfig = field(default_factory=ObservationConfig)


class NavigationCore:
    """B navigation episodes stepped together (see module docstring).

    ``flows[i % len(flows)]`` is episode slot i's flow, unless ``pools`` gives
    slot i a list of flow indices: then each episode in that slot draws its flow
    from that list with the episode's own generator (so the seed decides it).
    ``layouts`` (one per flow, None = ``config.layout``) lets flows of one batch
    use different spawn layouts.
    """

    def __init__(self, flows, n: int = 1, config: EnvConfig = EnvConfig(), layouts=None, pools=None):
        self.flows = list(flows) if isinstance(flows, (list, tuple)) else [flows]
        for f in self.flows:
            check_flow(f)
        self.n = int(n)
        self.cfg = config
        self.layout = make_layout(config.layout)
        self.layouts = [self.layout if lay is None else make_layout(lay)
                        for lay in (layouts if layouts is not None else [None] * len(self.flows))]
        if len(self.layouts) != len(self.flows):
            raise ValueError(f"layouts: {len(self.layouts)} given for {len(self.flows)} flows")
        self.pools = None if pools is None else [np.asarray(p, dtype=np.int64) for p in pools]
        self._charts: dict[int, Chart] = {}
        self._routes: dict[int, ChartRoute] = {}
        if self.pools is not None and len(self.pools) != self.n:
            raise ValueError(f"pools: {len(self.pools)} given for {self.n} slots")
        self.reward_cfg = make_reward(config.reward)
        self.flow_index = np.arange(self.n) % len(self.flows)
        self.gpr = BatchedFlowReconstructor(self.n, config.gpr)
        z = np.zeros(self.n)
        self.state = VesselState.at(z, z, z)
        self.goal = np.zeros((self.n, 2))
        self.start = np.zeros((self.n, 2))
        self.t0 = z.copy()
        self.steps = np.zeros(self.n, dtype=np.int64)
        self.prev_action = np.zeros((self.n, 2))
        self.flow_true = np.zeros((self.n, 2))      # true flow at p_k (drives the physics)
        self.flow_measured = np.zeros((self.n, 2))  # what the sensor reports at p_k
        self.energy = np.zeros((self.n, 2))         # cumulative (thrust impulse N s, electrical J)
        self.path_length = z.copy()
        self.term_sums = {k: z.copy() for k in TERMS}
        self.spawn_valid = np.ones(self.n, dtype=bool)
        self.rngs = [np.random.default_rng(i) for i in range(self.n)]
        self.episode_index = np.zeros(self.n, dtype=np.int64)

    # ---- helpers -----------------------------------------------------------------
    def time(self, idx=slice(None)):
        return self.t0[idx] + self.steps[idx] * self.cfg.dt

    def sample_flow(self, x, y, t, idx):
        """True flow (B', 2) for the slots ``idx`` (an index array)."""
        out = np.full((len(idx), 2), np.nan)
        fi = self.flow_index[idx]
        for f_i in np.unique(fi):
            sel = fi == f_i
            u, v = self.flows[f_i].velocity(x[sel], y[sel], t[sel])
            out[sel, 0] = u
            out[sel, 1] = v
        return out

    def flow_chart(self, f_i: int) -> Chart:
        """Flow f_i's chart raster, built on first use (the same raster the flow sim node publishes)."""
        ch = self._charts.get(f_i)
        if ch is None:
            ch = self._charts[f_i] = Chart.of_flow(self.flows[f_i], self.cfg.chart_resolution)
        return ch

    def route_plans(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, 2) the waypoint each slot steers at and (n,) its route's remaining length (m): the chart
        route's (``observation.route_clearance``), the goal and the straight distance where it is in sight."""
        ocfg = self.cfg.observation
        routes = []
        for f_i in self.flow_index:
            r = self._routes.get(f_i)
            if r is None:
                r = self._routes[f_i] = ChartRoute(self.flow_chart(f_i), ocfg.route_clearance, ocfg.route_cell)
            routes.append(r)
        return route_plans(routes, self.state.x, self.state.y, self.goal, ocfg.route_lookahead)

    def chart(self):
        """Navigable water (B, N, N) on each slot's observation grid (rows y, columns x)."""
        off = self.cfg.gpr.offsets()
        X = self.state.x[:, None, None] + off[None, None, :]
        Y = self.state.y[:, None, None] + off[None, :, None]
        X, Y = np.broadcast_arrays(X, Y)
        out = np.ones(X.shape, dtype=bool)
        for f_i in np.unique(self.flow_index):
            sel = self.flow_index == f_i
            out[sel] = self.flow_chart(f_i).water_at(X[sel], Y[sel])
        return out

    def _measure(self, idx):
        """Sample the flow at the slots' current pose, feed the GPR (finite samples only)."""
        t = self.time(idx)
        true = self.sample_flow(self.state.x[idx], self.state.y[idx], t, idx)
        self.flow_true[idx] = true
        meas = true.copy()
        if self.cfg.sensor_noise > 0:
            for j, i in enumerate(idx):
                meas[j] += self.rngs[i].normal(0.0, self.cfg.sensor_noise, 2)
        if self.cfg.sensor_dropout > 0:     # khalasi_flow_sim.FlowSensor's rule: lost iff uniform < dropout
            for j, i in enumerate(idx):
                if self.rngs[i].random() < self.cfg.sensor_dropout:
                    meas[j] = np.nan        # no sample: the GPR skips it, as the node's does
        self.flow_measured[idx] = meas
        ok = np.all(np.isfinite(meas), axis=1)
        mask = np.zeros(self.n, dtype=bool)
        mask[idx[ok]] = True
        if mask.any():
            xs, ys, ts, us, vs = (np.zeros(self.n) for _ in range(5))
            xs[idx], ys[idx], ts[idx] = self.state.x[idx], self.state.y[idx], t
            us[idx], vs[idx] = np.nan_to_num(meas[:, 0]), np.nan_to_num(meas[:, 1])
            self.gpr.add(xs, ys, ts, us, vs, mask=mask)

    def observe(self):
        mean, std = self.gpr.predict(self.state.x, self.state.y)
        grads = grid_gradients(mean, self.cfg.gpr.resolution)
        ocfg = self.cfg.observation
        flow = self.flow_measured
        if self.cfg.sensor_dropout > 0:     # a lost sample reads the reconstruction at the vessel (the node's rule)
            flow = np.where(np.isfinite(flow), flow, centre_flow(mean))
        goal, remaining = self.route_plans() if ocfg.route_clearance > 0 else (self.goal, None)
        return build_observation(ocfg, mean=mean, std=std, prior_std=self.gpr.signal_std,
                                 water=self.chart() if ocfg.chart else None,
                                 time_left=1.0 - self.steps / self.cfg.max_steps if ocfg.time_left else None,
                                 gradients=grads, x=self.state.x, y=self.state.y, yaw=self.state.yaw,
                                 surge=self.state.surge, yaw_rate=self.state.yaw_rate,
                                 goal_x=goal[:, 0], goal_y=goal[:, 1],
                                 flow_u=np.nan_to_num(flow[:, 0]),
                                 flow_v=np.nan_to_num(flow[:, 1]), route_remaining=remaining)

    # ---- episode control ------------------------------------------------------------
    def reset(self, idx, seeds=None, episode_index=None, start=None, goal=None, t0=None, yaw=None):
        """Start new episodes in slots ``idx``; per-slot seeds make them reproducible.

        ``start``, ``goal`` (len(idx), 2), ``t0`` and ``yaw`` override the layout's draw.
        """
        idx = np.atleast_1d(np.asarray(idx, dtype=np.int64))
        for j, i in enumerate(idx):
            if seeds is not None:
                self.rngs[i] = np.random.default_rng(seeds[j])
            if episode_index is not None:
                self.episode_index[i] = episode_index[j]
            rng = self.rngs[i]
            if self.pools is not None and len(self.pools[i]) > 1:
                self.flow_index[i] = self.pools[i][rng.integers(len(self.pools[i]))]
            elif self.pools is not None:
                self.flow_index[i] = self.pools[i][0]
            flow = self.flows[self.flow_index[i]]
            self.t0[i] = rng.uniform(0.0, phase_period(flow)) if t0 is None else t0[j]
            s, g, valid = self.layouts[self.flow_index[i]].sample(flow, rng, index=int(self.episode_index[i]),
                                                                    t=self.t0[i])
            if start is not None:
                s = np.asarray(start[j], dtype=float)
            if goal is not None:
                g = np.asarray(goal[j], dtype=float)
            self.spawn_valid[i] = valid
            bearing = np.arctan2(g[1] - s[1], g[0] - s[0])
            h = bearing + rng.uniform(-self.cfg.heading_noise, self.cfg.heading_noise) if yaw is None else yaw[j]
            self.state.x[i], self.state.y[i] = s
            self.state.yaw[i] = (h + np.pi) % (2 * np.pi) - np.pi
            self.state.surge[i] = 0.0
            self.state.yaw_rate[i] = 0.0
            self.goal[i] = g
            self.start[i] = s
        self.steps[idx] = 0
        self.prev_action[idx] = 0.0
        self.energy[idx] = 0.0
        self.path_length[idx] = 0.0
        for k in TERMS:
            self.term_sums[k][idx] = 0.0
        self.gpr.reset(idx)
        self._measure(idx)

    def step(self, action):
        """Advance every slot one control step; returns (reward, status, info arrays)."""
        cfg = self.cfg
        a = np.asarray(action, dtype=np.float64).reshape(self.n, 2)
        a_clean = np.clip(np.nan_to_num(a, nan=0.0), -1.0, 1.0)
        thrust = action_to_thrust(a_clean, cfg.vessel)
        thrust, _ = sanitize_thrust(thrust, cfg.vessel)
        d_prev = np.hypot(*(self.goal - np.stack([self.state.x, self.state.y], -1)).T)
        flow = np.nan_to_num(self.flow_true)   # a slot is never stepped from a dry pose
        new = vessel_step(self.state, thrust[:, 0], thrust[:, 1], flow[:, 0], flow[:, 1], cfg.dt, cfg.vessel)
        imp, el = step_energy(thrust[:, 0], thrust[:, 1], cfg.dt, cfg.vessel)
        self.energy[:, 0] += imp
        self.energy[:, 1] += el
        self.path_length += np.hypot(new.x - self.state.x, new.y - self.state.y)
        ground_speed = np.hypot(new.x - self.state.x, new.y - self.state.y) / cfg.dt
        flow_speed = np.hypot(flow[:, 0], flow[:, 1])
        self.state = new
        self.steps += 1
        all_idx = np.arange(self.n)
        self._measure(all_idx)
        status = np.empty(self.n, dtype=np.int64)
        for f_i in np.unique(self.flow_index):
            sel = self.flow_index == f_i
            status[sel] = classify(new.x[sel], new.y[sel], self.goal[sel, 0], self.goal[sel, 1], cfg.goal_radius,
                                   self.flows[f_i].bounds, self.flow_true[sel, 0], self.flow_true[sel, 1],
                                   self.steps[sel], cfg.max_steps)
        d_now = np.hypot(*(self.goal - np.stack([new.x, new.y], -1)).T)
        failed = (status != RUNNING) & (status != REACHED) & (status != TIMED_OUT)
        terms = reward_terms(self.reward_cfg, d_prev=d_prev, d_now=d_now, reached=status == REACHED,
                             failed=failed, action=a_clean, prev_action=self.prev_action,
                             thrust_left=thrust[:, 0], thrust_right=thrust[:, 1],
                             max_thrust=cfg.vessel.max_thrust, ground_speed=ground_speed, flow_speed=flow_speed,
                             timed_out=status == TIMED_OUT)
        reward = sum(terms.values())
        for k in TERMS:
            self.term_sums[k] += terms[k]
        self.prev_action = a_clean
        info = {"thrust": thrust, "status": status, "distance": d_now}
        return reward, status, info

    def episode_record(self, i: int) -> dict:
        """Summary of slot i's episode so far (call when it ends)."""
        return {"flow_index": int(self.flow_index[i]), "episode_index": int(self.episode_index[i]),
                "steps": int(self.steps[i]), "thrust_impulse": float(self.energy[i, 0]),
                "electrical": float(self.energy[i, 1]), "path_length": float(self.path_length[i]),
                "reward_terms": {k: float(v[i]) for k, v in self.term_sums.items()},
                "return": float(sum(v[i] for v in self.term_sums.values()))}


def timeout_is_terminal(cfg: EnvConfig) -> bool:
    """A time-out ends the episode as an outcome (not a truncation) iff the state shows the time left."""
    return bool(cfg.observation.time_left)


def _spaces(cfg: EnvConfig):
    N = cfg.gpr.grid_size
    obs = gym.spaces.Dict({
        "grid": gym.spaces.Box(-np.inf, np.inf, (cfg.observation.grid_channels, N, N), np.float32),
        "state": gym.spaces.Box(-np.inf, np.inf, (cfg.observation.state_dim,), np.float32),
        **({"route_remaining": gym.spaces.Box(0.0, np.inf, (), np.float32)} if cfg.observation.route_remaining else {}),
    })
    act = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    return obs, act


class NavigationEnv(gym.Env):
    """Single-episode gymnasium env over :class:`NavigationCore` (B = 1)."""

    metadata = {"render_modes": []}

    def __init__(self, flow, config: EnvConfig = EnvConfig(), **overrides):
        if overrides:
            config = replace(config, **overrides)
        self.flow = flow
        self.config = config
        self.core = NavigationCore([flow], 1, config)
        self.observation_space, self.action_space = _spaces(config)
        self._episode = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = options or {}
        ep_seed = int(self.np_random.integers(2 ** 63)) if seed is None else seed
        idx = options.get("episode_index", self._episode)
        self._episode += 1
        ov = {k: ([options[k]] if k in options else None) for k in ("start", "goal", "t0", "yaw")}
        self.core.reset([0], seeds=[ep_seed], episode_index=[idx], **ov)
        return self._obs(), self._info()

    def _obs(self):
        o = self.core.observe()
        return {k: v[0] for k, v in o.items()}

    def _info(self, status=RUNNING):
        c = self.core
        return {"status": STATUS_NAMES[int(status)], "x": float(c.state.x[0]), "y": float(c.state.y[0]),
                "yaw": float(c.state.yaw[0]), "t": float(c.time(0)), "steps": int(c.steps[0]),
                "goal": c.goal[0].copy(), "thrust_impulse": float(c.energy[0, 0]), "electrical": float(c.energy[0, 1]),
                "spawn_valid": bool(c.spawn_valid[0])}

    def step(self, action):
        reward, status, info = self.core.step(np.asarray(action).reshape(1, 2))
        s = int(status[0])
        terminal_timeout = timeout_is_terminal(self.config)
        terminated = s != RUNNING and (s != TIMED_OUT or terminal_timeout)
        truncated = s == TIMED_OUT and not terminal_timeout
        out = self._info(s)
        out["thrust"] = info["thrust"][0]
        if terminated or truncated:
            out["episode"] = self.core.episode_record(0)
        return self._obs(), float(reward[0]), terminated, truncated, out


class VectorNavigationEnv:
    """B envs stepped together with one batched GPR; finished slots auto-reset.

    ``step`` returns ``(obs, reward, terminated, truncated, infos)`` where
    ``infos["final_obs"]`` holds the last observation of slots that ended this
    step (their entry in ``obs`` is already the new episode's first) and
    ``infos["episodes"]`` their episode records.
    """

    def __init__(self, flows, n: int, config: EnvConfig = EnvConfig(), seed: int = 0, layouts=None, pools=None):
        self.core = NavigationCore(flows, n, config, layouts=layouts, pools=pools)
        self.num_envs = n
        self.single_observation_space, self.single_action_space = _spaces(config)
        self._seq = np.random.SeedSequence(seed)
        self._episodes = 0

    def _new_seeds(self, k):
        return [int(s.generate_state(1, np.uint64)[0]) for s in self._seq.spawn(k)]

    def reset(self):
        idx = np.arange(self.num_envs)
        self.core.reset(idx, seeds=self._new_seeds(self.num_envs),
                        episode_index=np.arange(self.num_envs) + self._episodes)
        self._episodes += self.num_envs
        return self.core.observe()

    def step(self, actions):
        reward, status, _ = self.core.step(actions)
        done = status != RUNNING
        if timeout_is_terminal(self.core.cfg):
            terminated, truncated = done, np.zeros_like(done)
        else:
            terminated, truncated = done & (status != TIMED_OUT), status == TIMED_OUT
        infos = {"status": status}
        if done.any():
            final = self.core.observe()
            idx = np.flatnonzero(done)
            infos["final_obs"] = {k: v[idx] for k, v in final.items()}
            infos["done_idx"] = idx
            infos["episodes"] = [{**self.core.episode_record(i), "status": STATUS_NAMES[int(status[i])]} for i in idx]
            self.core.reset(idx, seeds=self._new_seeds(len(idx)), episode_index=np.arange(len(idx)) + self._episodes)
            self._episodes += len(idx)
        return self.core.observe(), reward, terminated, truncated, infos
