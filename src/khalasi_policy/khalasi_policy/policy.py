"""Trained policies: save, load (weights only) and act on batched observations.

A policy file is a ``torch.save`` of a dict holding only tensors, numbers and
strings: ``{"format": "khalasi-policy-1", "state_dict": {...},
"sac": json, "env": json, "meta": json, "extra": json}``; it loads with
``torch.load(..., weights_only=True)``.  ``load_policy("khalasi")`` and
``load_policy("naive")`` return the shipped ones from ``khalasi_policy/policies``.
"""
from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from khalasi_gpr import GPRConfig
from khalasi_thrusters import VesselParams

from .controllers import GoToGoalController, crab_toward_goal, steer_around_land
from .env import EnvConfig
from .observation import STATE_DIM, ObservationConfig, chart_channel, made_good, set_onshore, shore_within
from .sac import SAC, SACConfig

FORMAT = "khalasi-policy-1"
SHIPPED_DIR = Path(__file__).parent / "policies"


class PolicyLoadError(ValueError):
    """A policy file is missing, not a Khalasi policy, or does not fit the networks."""


def env_config_to_dict(cfg: EnvConfig) -> dict:
    d = asdict(cfg)
    d["gpr"] = cfg.gpr.as_dict()
    return d


def env_config_from_dict(d: dict) -> EnvConfig:
    d = dict(d)
    gpr = GPRConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.pop("gpr").items()})
    vessel = VesselParams(**d.pop("vessel"))
    obs = ObservationConfig(**d.pop("observation"))
    return replace(EnvConfig(), gpr=gpr, vessel=vessel, observation=obs, **d)


ACT_BLOCK = 16   # rows per network call in Policy.act (batch-invariant actions)


def _require_chart(chart, cell_size, what: str) -> None:
    if chart is None or cell_size is None:
        raise ValueError(f"{what} needs the observation's chart channel and its cell size")


def apply_prior(residual, state, sac_cfg: SACConfig, *, flow_scale: float, chart=None,
                cell_size: float | None = None, distance_scale: float | None = None,
                deadline_s: float | None = None, max_speed: float | None = None,
                route_remaining=None) -> np.ndarray:
    """The executed action of a residual policy: clip(go-to-goal prior + max(residual, floor), -1, 1).

    Without a prior (``sac_cfg.prior_cruise == 0``) the actor's output is the
    action (floored likewise).  ``sac_cfg.residual_floor`` -1 (the default)
    leaves the actor's tanh output as it is; with ``sac_cfg.shield_speed`` > 0
    the floor applies only to rows whose velocity made good (:func:`made_good`,
    ``flow_scale`` = the observation's) is below that speed, and with
    ``sac_cfg.shield_clearance`` > 0 only to those of them with no dry cell of
    ``chart`` ((B, N, N), the observation's chart channel, cells of
    ``cell_size`` m) within the clearance; ``sac_cfg.shield_near_land`` > 0
    adds the rows with a dry cell within that distance, whatever their speed,
    and ``sac_cfg.shield_onshore`` > 0 those within that distance of dry cells
    whose velocity over ground points toward them (:func:`set_onshore`), where
    ``sac_cfg.shield_onshore_full`` flies the prior at full duty instead (the residual set aside);
    ``sac_cfg.shield_gain`` k > 0 raises a shielded row's floor by k times its
    shortfall (shield speed minus made good, m/s); ``sac_cfg.shield_deadline`` f > 0
    raises each row's shield speed to its distance to the steer point (state 0-1
    times ``distance_scale``) over f times its time left (state 10 times
    ``deadline_s``, s: :func:`shield_speeds`).  ``sac_cfg.governor_speed``
    > 0 caps the residual at 0 where the speed made good is above it
    (with ``sac_cfg.governor_clearance`` > 0 only where no dry cell lies within that distance).
    With ``sac_cfg.prior_avoid`` > 0
    the prior steers around the chart's land (:func:`steer_around_land`, goal
    offsets scaled by ``distance_scale`` m), and floor and residual are taken
    from that steered prior.  With ``sac_cfg.prior_crab`` > 0 the prior then steers the heading that holds
    that bearing over ground in the measured current (:func:`crab_toward_goal`; ``max_speed``, m/s, the
    vessel's, default :class:`VesselParams`'), with ``sac_cfg.prior_crab_upstream`` false only where the
    measured current has no component against that bearing.  ``route_remaining`` (B,) m, the observation's
    key of that name, is the pace's distance with ``sac_cfg.shield_pace_route`` (:func:`pace_distance`).
    Training (the env's action) and :meth:`Policy.act` both go through here, so a residual policy acts the
    same everywhere.
    """
    residual = np.asarray(residual, dtype=np.float32)
    raw_state = state                   # the observation's state; ``state`` below becomes the steered prior's
    onshore = None                      # rows set onto land within sac_cfg.shield_onshore (when it is on)
    if sac_cfg.residual_floor > -1.0:
        floored = np.maximum(residual, np.float32(sac_cfg.residual_floor))
        if sac_cfg.shield_speed > 0:
            shortfall = shield_speeds(state, sac_cfg, distance_scale=distance_scale, deadline_s=deadline_s,
                                      chart=chart, cell_size=cell_size, flow_scale=flow_scale,
                                      route_remaining=route_remaining) - made_good(state, flow_scale)
            stalled = shortfall > 0
            if sac_cfg.shield_gain > 0:
                raised = sac_cfg.residual_floor + sac_cfg.shield_gain * np.maximum(shortfall, 0.0)
                floored = np.maximum(residual, raised[:, None].astype(np.float32))
            if max(sac_cfg.shield_clearance, sac_cfg.shield_near_land, sac_cfg.shield_onshore) > 0:
                _require_chart(chart, cell_size, "a chart-aware shield (sac.shield_clearance, shield_near_land or "
                                                 "shield_onshore > 0)")
            if sac_cfg.shield_clearance > 0:
                stalled &= ~shore_within(chart, cell_size, sac_cfg.shield_clearance)
            if sac_cfg.shield_near_land > 0:
                stalled |= shore_within(chart, cell_size, sac_cfg.shield_near_land)
            if sac_cfg.shield_onshore > 0:
                onshore = set_onshore(state, chart, cell_size, sac_cfg.shield_onshore, flow_scale)
                stalled |= onshore
            floored = np.where(stalled[:, None], floored, residual)
        residual = floored
    if sac_cfg.governor_speed > 0:
        fast = made_good(state, flow_scale) > sac_cfg.governor_speed
        if sac_cfg.governor_clearance > 0:
            _require_chart(chart, cell_size, "a governor in open water only (sac.governor_clearance > 0)")
            fast &= ~shore_within(chart, cell_size, sac_cfg.governor_clearance)
        residual = np.where(fast[:, None], np.minimum(residual, np.float32(0.0)), residual)
    if not sac_cfg.prior_cruise:
        return _ahead_only(residual, sac_cfg, chart, cell_size)
    if sac_cfg.prior_avoid > 0:
        if chart is None or cell_size is None or distance_scale is None:
            raise ValueError("a chart-aware prior (sac.prior_avoid > 0) needs the observation's chart channel, "
                             "its cell size and the distance scale")
        state = steer_around_land(state, chart, cell_size, sac_cfg.prior_avoid, distance_scale)
    if sac_cfg.prior_crab > 0:
        crabbed = crab_toward_goal(state, sac_cfg.prior_crab, flow_scale,
                                   VesselParams().max_speed if max_speed is None else max_speed)
        if not sac_cfg.prior_crab_upstream:
            crabbed = np.where(against_current(state)[:, None], state, crabbed).astype(np.float32)
        state = crabbed
    prior = GoToGoalController(cruise=sac_cfg.prior_cruise, gain=sac_cfg.prior_gain).act({"state": state})
    action = np.clip(prior + residual, -1.0, 1.0).astype(np.float32)
    if sac_cfg.shield_pace > 0:
        # ahead of the pace in a weak current behind: steer only (zero cruise, ahead only), the current carries it
        ahead = pace_rows(raw_state, sac_cfg, flow_scale) & (made_good(raw_state, flow_scale) > pace_speed(
            raw_state, sac_cfg.shield_pace, distance_scale, deadline_s,
            pace_distance(raw_state, sac_cfg, distance_scale, route_remaining)))
        if sac_cfg.shield_pace_clearance > 0:
            _require_chart(chart, cell_size, "a pace in open water only (sac.shield_pace_clearance > 0)")
            ahead &= ~shore_within(chart, cell_size, sac_cfg.shield_pace_clearance)
        steer = np.maximum(GoToGoalController(cruise=0.0, gain=sac_cfg.prior_gain).act({"state": state}), 0.0)
        action = np.where(ahead[:, None], steer, action).astype(np.float32)
    # shield_onshore_full needs shield_onshore (SACConfig), so ``onshore`` is set whenever it is on
    full = onshore[:, None] if sac_cfg.shield_onshore_full else None
    if full is not None:
        action = np.where(full, prior, action)              # the residual set aside on the rows set onshore
    action = _ahead_only(action, sac_cfg, chart, cell_size)
    if full is not None:
        # the prior as it flies (ahead-only applied) scaled to full duty on its stronger thruster: its heading
        # kept, all the thrust there is (a prior of zero thrust stays zero)
        peak = np.abs(action).max(axis=1, keepdims=True)
        action = np.where(full & (peak > 1e-6), action / np.where(peak > 1e-6, peak, 1.0), action)
    return action.astype(np.float32)


def _ahead_only(action, sac_cfg: SACConfig, chart, cell_size) -> np.ndarray:
    """``action`` with astern clipped off (at 0) on the rows with no dry chart cell within
    ``sac_cfg.ahead_only_clearance`` m (0: unchanged)."""
    if not sac_cfg.ahead_only_clearance > 0:
        return action
    _require_chart(chart, cell_size, "ahead only in open water (sac.ahead_only_clearance > 0)")
    open_water = ~shore_within(chart, cell_size, sac_cfg.ahead_only_clearance)
    return np.where(open_water[:, None], np.maximum(action, np.float32(0.0)), action).astype(np.float32)


def against_current(state) -> np.ndarray:
    """Rows (B,) whose measured current (state 4-5) has a component against the goal offset (state 0-1), both
    in the body frame (their scales are positive, so the sign of the dot product is the world's)."""
    s = np.asarray(state, dtype=np.float64)
    return s[:, 4] * s[:, 0] + s[:, 5] * s[:, 1] < 0


def shield_speeds(state, sac_cfg: SACConfig, *, distance_scale: float | None = None,
                  deadline_s: float | None = None, chart=None, cell_size: float | None = None,
                  flow_scale: float | None = None, route_remaining=None) -> np.ndarray:
    """Each row's shield speed (m/s, (B,)): ``sac_cfg.shield_speed``, or with ``sac_cfg.shield_deadline`` f
    the larger of it and distance / (f x time left), the speed that reaches the steer point with 1 - f of the
    remaining time to spare.  Distance = |state 0-1| x ``distance_scale`` (the goal in open water; a routed
    policy's waypoint, nearer, around land); time left = state 10 x ``deadline_s``.  At the deadline the speed
    is unbounded, so the proportional floor (``shield_gain``) saturates: the last seconds go at full duty.
    With ``sac_cfg.shield_deadline_upstream`` the schedule holds only on rows whose measured current (state 4-5,
    body frame like the goal offset) has a component against the goal direction; on those rows the speed is
    at least ``sac_cfg.shield_upstream_speed`` (with ``sac_cfg.shield_upstream_clearance`` > 0 only on rows
    with no dry cell of ``chart`` within that distance).  With ``sac_cfg.shield_pace`` f the speed is at least
    the distance / (f x time left) on the rows of :func:`pace_rows` (``flow_scale``: the observation's; the
    distance :func:`pace_distance`'s, ``route_remaining`` with ``sac_cfg.shield_pace_route``)."""
    s = np.asarray(state, dtype=np.float64)
    base = np.full(len(s), float(sac_cfg.shield_speed))
    if sac_cfg.shield_upstream_speed > 0 or sac_cfg.shield_deadline_upstream:
        against = against_current(s)
    if sac_cfg.shield_upstream_speed > 0:
        raise_up = against
        if sac_cfg.shield_upstream_clearance > 0:
            _require_chart(chart, cell_size, "an upstream shield speed in open water only "
                                             "(sac.shield_upstream_clearance > 0)")
            raise_up = against & ~shore_within(chart, cell_size, sac_cfg.shield_upstream_clearance)
        base = np.where(raise_up, np.maximum(base, sac_cfg.shield_upstream_speed), base)
    if sac_cfg.shield_pace > 0:
        rows = pace_rows(s, sac_cfg, flow_scale)
        pace = pace_speed(s, sac_cfg.shield_pace, distance_scale, deadline_s,
                          pace_distance(s, sac_cfg, distance_scale, route_remaining))
        base = np.where(rows, np.maximum(base, pace), base)
    if not sac_cfg.shield_deadline > 0:
        return base
    scheduled = np.maximum(base, pace_speed(s, sac_cfg.shield_deadline, distance_scale, deadline_s))
    if sac_cfg.shield_deadline_upstream:
        scheduled = np.where(against, scheduled, base)
    return scheduled


def pace_speed(state, fraction: float, distance_scale: float | None, deadline_s: float | None,
               distance=None) -> np.ndarray:
    """The speed (m/s, (B,)) that covers ``distance`` (m, (B,); default the steer point's, |state 0-1| x
    ``distance_scale``) in ``fraction`` of the time left (state 10 x ``deadline_s``); unbounded where no time
    is left."""
    s = np.asarray(state, dtype=np.float64)
    if distance_scale is None or deadline_s is None or s.shape[1] <= STATE_DIM:
        raise ValueError("a deadline-aware shield or pace (sac.shield_deadline or shield_pace > 0) needs the "
                         "state's time left, the distance scale and the deadline (s)")
    if distance is None:
        distance = np.hypot(s[:, 0], s[:, 1]) * distance_scale
    time_left = fraction * np.clip(s[:, STATE_DIM], 0.0, 1.0) * float(deadline_s)
    return np.where(time_left > 0, distance / np.maximum(time_left, 1e-9), np.inf)


def pace_distance(state, sac_cfg: SACConfig, distance_scale: float | None, route_remaining=None):
    """The pace's distance (m, (B,)): with ``sac_cfg.shield_pace_route`` the larger of the route's remaining
    length (``route_remaining``, the observation's key) and the steer point's distance (the state's offset
    is clipped at 3 distance scales per axis); else None (:func:`pace_speed`'s steer point)."""
    if not sac_cfg.shield_pace_route:
        return None
    if route_remaining is None:
        raise ValueError("a pace on the route's remaining length (sac.shield_pace_route) needs the observation's "
                         "route_remaining (env.observation.route_remaining: true)")
    s = np.asarray(state, dtype=np.float64)
    remaining = np.asarray(route_remaining, dtype=np.float64).reshape(-1)
    if remaining.shape != (len(s),):
        raise ValueError(f"route_remaining has {remaining.shape} rows, the state {len(s)}")
    return np.maximum(np.nan_to_num(remaining, nan=0.0), np.hypot(s[:, 0], s[:, 1]) * float(distance_scale))


def pace_rows(state, sac_cfg: SACConfig, flow_scale: float | None) -> np.ndarray:
    """Rows (B,) the pace (``sac_cfg.shield_pace``) applies to: a measured current (state 4-5 x ``flow_scale``)
    weaker than ``sac_cfg.shield_pace_current`` m/s with no component against the goal direction."""
    if flow_scale is None:
        raise ValueError("a pace (sac.shield_pace > 0) needs the observation's flow scale")
    s = np.asarray(state, dtype=np.float64)
    return ~against_current(s) & (float(flow_scale) * np.hypot(s[:, 4], s[:, 5]) < sac_cfg.shield_pace_current)


class Policy:
    """A SAC actor + encoder with the env configuration it was trained under.

    ``deadline_s`` is the time (s) the state's time left (entry 10, when observed) is a fraction of, for
    the deadline-aware shield: the step budget it was trained under (``max_steps * dt``).  A caller flying
    to another deadline passes it to :meth:`act` (the pilot its node's ``deadline_s``, an evaluation its
    step budget), so one Policy shared by several pilots serves each its own deadline.
    """

    def __init__(self, agent: SAC, sac_cfg: SACConfig, env_cfg: EnvConfig, meta: dict | None = None):
        self.agent = agent
        self.sac_config = sac_cfg
        self.env_config = env_cfg
        self.meta = dict(meta or {})
        self.name = self.meta.get("name", "policy")
        self.deadline_s = float(env_cfg.max_steps * env_cfg.dt)
        if sac_cfg.shield_pace_route and not env_cfg.observation.route_remaining:
            raise ValueError("a pace on the route's remaining length (sac.shield_pace_route) needs an observation "
                             "with the route's remaining length (env.observation.route_remaining: true)")

    @torch.no_grad()
    def act(self, obs, deterministic: bool = True, deadline_s: float | None = None) -> np.ndarray:
        """Actions (B, 2) in [-1, 1] for a batch {"grid": (B,4,N,N), "state": (B,10)}; ``deadline_s``
        (s, default :attr:`deadline_s`) is the deadline the state's time left is a fraction of.

        The batch runs through the networks in zero-padded blocks of exactly
        ``ACT_BLOCK`` rows, so each row's action is bit-identical whatever else
        is in the batch: CPU BLAS picks its kernels by batch size, and a 1e-7
        difference in an action grows into a different trajectory within a few
        hundred steps (measured: the same seeded episode spent 3491 or 3530 N s
        depending on whether 3 or 10 episodes were evaluated together).  With
        it, an episode's result does not depend on how many run beside it, and
        the node (batch 1) reproduces any batched evaluation exactly.
        """
        grid = np.asarray(obs["grid"], dtype=np.float32)
        state = np.asarray(obs["state"], dtype=np.float32)
        if grid.ndim == 3:
            grid, state = grid[None], state[None]
        n = len(grid)
        pad = -n % ACT_BLOCK
        if pad:
            grid = np.concatenate([grid, np.zeros((pad,) + grid.shape[1:], np.float32)])
            state = np.concatenate([state, np.zeros((pad,) + state.shape[1:], np.float32)])
        out = [self.agent.act(torch.from_numpy(grid[i:i + ACT_BLOCK]), torch.from_numpy(state[i:i + ACT_BLOCK]),
                              deterministic=deterministic).numpy() for i in range(0, len(grid), ACT_BLOCK)]
        return apply_prior(np.concatenate(out)[:n], state[:n], self.sac_config,
                           flow_scale=self.env_config.observation.flow_scale, chart=chart_channel(grid[:n]),
                           cell_size=self.env_config.gpr.resolution,
                           distance_scale=self.env_config.observation.distance_scale,
                           deadline_s=self.deadline_s if deadline_s is None else float(deadline_s),
                           max_speed=self.env_config.vessel.max_speed,
                           route_remaining=obs.get("route_remaining"))    # pace_distance checks it


def with_shield(policy: Policy, speed: float, floor: float = 0.0, clearance: float = 0.0,
                gain: float = 0.0, near_land: float = 0.0, onshore: float = 0.0, deadline: float = 0.0,
                deadline_upstream: bool = False, upstream_speed: float = 0.0,
                upstream_clearance: float = 0.0, onshore_full: bool = False) -> Policy:
    """The same networks behind a progress shield (``SACConfig.shield_speed``).

    Where the velocity made good is below ``speed`` m/s, no thruster runs more
    than ``-floor`` below the prior's duty (``floor`` 0: never below the
    prior); elsewhere the policy acts as it was trained.  ``clearance`` > 0 (m)
    makes it chart-aware (``SACConfig.shield_clearance``): no push within that
    distance of a dry cell, ``near_land`` > 0 (m) holds the floor within that
    distance of one whatever the speed (``SACConfig.shield_near_land``),
    ``onshore`` > 0 (m) within that distance of land the boat is being set
    onto (``SACConfig.shield_onshore``; ``onshore_full``: there the prior at full duty instead,
    ``SACConfig.shield_onshore_full``); these need a policy that observes the
    chart.  ``gain`` > 0 makes it proportional (``SACConfig.shield_gain``),
    ``deadline`` f in (0, 1] deadline-aware (``SACConfig.shield_deadline``; needs
    a policy that observes the time left; ``deadline_upstream``: only against the
    current, ``SACConfig.shield_deadline_upstream``); ``upstream_speed`` (m/s) the shield speed against
    the current (``SACConfig.shield_upstream_speed``; ``upstream_clearance`` (m): only that far from land,
    ``SACConfig.shield_upstream_clearance``).  Needs a residual policy.
    """
    if not policy.sac_config.prior_cruise:
        raise ValueError(f"{policy.name}: a progress shield needs a residual policy (sac.prior_cruise > 0)")
    cfg = replace(policy.sac_config, residual_floor=float(floor), shield_speed=float(speed),
                  shield_clearance=float(clearance), shield_gain=float(gain), shield_near_land=float(near_land),
                  shield_onshore=float(onshore), shield_deadline=float(deadline),
                  shield_deadline_upstream=bool(deadline_upstream), shield_upstream_speed=float(upstream_speed),
                  shield_upstream_clearance=float(upstream_clearance), shield_onshore_full=bool(onshore_full))
    meta = dict(policy.meta, shield={"speed": float(speed), "floor": float(floor), "clearance": float(clearance),
                                     "gain": float(gain), "near_land": float(near_land), "onshore": float(onshore),
                                     "deadline": float(deadline), "deadline_upstream": bool(deadline_upstream),
                                     "upstream_speed": float(upstream_speed),
                                     "upstream_clearance": float(upstream_clearance),
                                     "onshore_full": bool(onshore_full), "of": policy.name})
    return Policy(policy.agent, cfg, policy.env_config, meta)


def with_governor(policy: Policy, speed: float, clearance: float = 0.0) -> Policy:
    """The same networks with a governor (``SACConfig.governor_speed``): above ``speed`` m/s made good no
    thruster runs above the prior's duty (``clearance`` > 0 m: only with no dry cell that near, which needs a
    policy that observes the chart).  Needs a residual policy; ``speed`` 0 turns it off."""
    if not policy.sac_config.prior_cruise:
        raise ValueError(f"{policy.name}: a governor needs a residual policy (sac.prior_cruise > 0)")
    cfg = replace(policy.sac_config, governor_speed=float(speed), governor_clearance=float(clearance))
    return Policy(policy.agent, cfg, policy.env_config,
                  dict(policy.meta, governor={"speed": float(speed), "clearance": float(clearance),
                                              "of": policy.name}))


def with_pace(policy: Policy, fraction: float, current: float = 0.3, clearance: float = 0.0,
              route: bool = False) -> Policy:
    """The same networks pacing a weak current behind (``SACConfig.shield_pace``): where the measured current is
    weaker than ``current`` m/s and does not oppose the goal direction, the shield speed is at least the pace that
    arrives in ``fraction`` of the time left, and ahead of it the boat only steers (``clearance`` > 0 m: only with
    no dry cell that near, which needs a policy that observes the chart).  ``route``: the distance is the chart
    route's remaining length (``SACConfig.shield_pace_route``; the observation gains ``route_remaining``, which
    needs a routed policy, ``with_route``).  Needs a shielded residual policy that observes the time left;
    ``fraction`` 0 turns it off."""
    cfg = replace(policy.sac_config, shield_pace=float(fraction), shield_pace_current=float(current),
                  shield_pace_clearance=float(clearance), shield_pace_route=bool(route))
    env_cfg = policy.env_config
    if route:
        if not env_cfg.observation.route_clearance > 0:
            raise ValueError("a pace on the route's remaining length needs a routed policy "
                             "(observation.route_clearance > 0: with_route / --route)")
        env_cfg = replace(env_cfg, observation=replace(env_cfg.observation, route_remaining=True))
    pace = {"fraction": float(fraction), "current": float(current), "clearance": float(clearance), "of": policy.name}
    if route:
        pace["route"] = True
    return Policy(policy.agent, cfg, env_cfg, dict(policy.meta, pace=pace))


def with_ahead_only(policy: Policy, clearance: float) -> Policy:
    """The same networks with no astern thrust beyond ``clearance`` m of charted land
    (``SACConfig.ahead_only_clearance``; needs a policy that observes the chart); 0 turns it off."""
    cfg = replace(policy.sac_config, ahead_only_clearance=float(clearance))
    return Policy(policy.agent, cfg, policy.env_config,
                  dict(policy.meta, ahead_only={"clearance": float(clearance), "of": policy.name}))


def with_prior_crab(policy: Policy, speed: float, upstream: bool = True) -> Policy:
    """The same networks with a crabbing prior (``SACConfig.prior_crab``): the prior holds the goal bearing over
    ground in the measured current, at a water speed of at least ``speed`` m/s (``upstream`` false: only where
    the current has no component against it).  Needs a residual policy; ``speed`` 0 turns it off."""
    if not policy.sac_config.prior_cruise:
        raise ValueError(f"{policy.name}: a crabbing prior needs a residual policy (sac.prior_cruise > 0)")
    cfg = replace(policy.sac_config, prior_crab=float(speed), prior_crab_upstream=bool(upstream or not speed))
    return Policy(policy.agent, cfg, policy.env_config,
                  dict(policy.meta, prior_crab={"speed": float(speed), "upstream": bool(upstream),
                                                "of": policy.name}))


def with_prior_avoid(policy: Policy, radius: float) -> Policy:
    """The same networks with a chart-aware prior (``SACConfig.prior_avoid``): within ``radius`` m of
    charted land that lies toward the goal, the prior steers around it.  Needs a residual policy that
    observes the chart; ``radius`` 0 turns it off."""
    if not policy.sac_config.prior_cruise:
        raise ValueError(f"{policy.name}: a chart-aware prior needs a residual policy (sac.prior_cruise > 0)")
    cfg = replace(policy.sac_config, prior_avoid=float(radius))
    return Policy(policy.agent, cfg, policy.env_config,
                  dict(policy.meta, prior_avoid={"radius": float(radius), "of": policy.name}))


def with_route(policy: Policy, clearance: float, lookahead: float = 30.0, cell: float = 2.0) -> Policy:
    """The same networks steering at a route around charted land (``ObservationConfig.route_clearance``):
    where land within ``clearance`` m blocks the straight line to the goal, the observation's goal is the
    route's waypoint up to ``lookahead`` m ahead.  Any policy: the route is planned on the chart (the
    ``map`` topic), not on the observation's chart channel; 0 turns it off."""
    obs = replace(policy.env_config.observation, route_clearance=float(clearance),
                  route_lookahead=float(lookahead), route_cell=float(cell))
    return Policy(policy.agent, policy.sac_config, replace(policy.env_config, observation=obs),
                  dict(policy.meta, route={"clearance": float(clearance), "lookahead": float(lookahead),
                                           "cell": float(cell), "of": policy.name}))


def save_policy(policy: Policy, path, extra: dict | None = None) -> None:
    keep = ("encoder.", "actor.")   # what acting needs; critics stay in the training checkpoint
    sd = {k: v.detach().clone() for k, v in policy.agent.state_dict().items() if k.startswith(keep)}
    blob = {"format": FORMAT, "state_dict": sd, "sac": json.dumps(policy.sac_config.as_dict()),
            "env": json.dumps(env_config_to_dict(policy.env_config)), "meta": json.dumps(policy.meta),
            "extra": json.dumps(extra or {})}
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)


def load_policy(name_or_path="khalasi") -> Policy:
    """Load a shipped policy by name or any policy file by path (weights only)."""
    p = Path(name_or_path)
    if not p.exists() and (SHIPPED_DIR / f"{name_or_path}.pt").exists():
        p = SHIPPED_DIR / f"{name_or_path}.pt"
    if not p.exists():
        shipped = sorted(q.stem for q in SHIPPED_DIR.glob("*.pt"))
        raise PolicyLoadError(f"no policy file {name_or_path!r} (shipped: {shipped})")
    try:
        blob = torch.load(p, weights_only=True, map_location="cpu")
    except Exception as e:  # anything unreadable is reported the same way
        raise PolicyLoadError(f"{p}: not a weights-only torch file ({type(e).__name__}: {e})") from e
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise PolicyLoadError(f"{p}: not a Khalasi policy file (expected format {FORMAT!r})")
    try:
        sac_cfg = SACConfig.from_dict(json.loads(blob["sac"]))
        env_cfg = env_config_from_dict(json.loads(blob["env"]))
        agent = SAC(sac_cfg)
        missing, unexpected = agent.load_state_dict(blob["state_dict"], strict=False)
        need = [k for k in missing if k.startswith(("encoder.", "actor."))]
        if need or unexpected:
            raise PolicyLoadError(f"{p}: weights do not fit the network "
                                  f"(missing {need[:3]}, unexpected {unexpected[:3]})")
    except PolicyLoadError:
        raise
    except Exception as e:  # a config or state dict that does not fit: one error naming the file
        raise PolicyLoadError(f"{p}: incompatible policy file ({type(e).__name__}: {e})") from e
    agent.eval()
    pol = Policy(agent, sac_cfg, env_cfg, json.loads(blob["meta"]))
    pol.extra = json.loads(blob.get("extra", "{}"))
    pol.path = p
    return pol
