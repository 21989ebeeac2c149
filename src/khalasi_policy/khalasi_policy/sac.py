"""CNN + Soft Actor-Critic, compact and CleanRL-readable.

Policy (networks), buffer and algorithm are separate, as in Stable-Baselines3:

* :class:`GridEncoder` - CNN on the (4, N, N) reconstruction -> ``feature_dim``;
  adaptive pooling lets one architecture take the 16 x 16 shipped grid or the
  paper's 64 x 64.  One encoder is shared by actor and critics and trained by the
  critic loss only (the actor sees detached features), which is what makes an
  update cheap enough for a CPU.
* :class:`Actor` - tanh-squashed Gaussian over [-1, 1]^2.
* :class:`Critic` - twin Q networks.
* :class:`ReplayBuffer` - float16 grids, float32 the rest.
* :class:`SAC` - twin-Q targets, Polyak-averaged target encoder + critics,
  automatic entropy tuning (target entropy -|A|).
"""
from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from .observation import GRID_CHANNELS, STATE_DIM

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


@dataclass(frozen=True)
class SACConfig:
    grid_size: int = 16
    grid_channels: int = 4
    state_dim: int = 10
    action_dim: int = 2
    channels: tuple = (16, 32)
    feature_dim: int = 64
    hidden: int = 256
    gamma: float = 0.99
    tau: float = 0.005
    lr: float = 3e-4
    batch_size: int = 256
    buffer_size: int = 300_000
    init_alpha: float = 0.2
    # Residual policy (0 = none): the executed action is clip(prior + actor output), the
    # prior the flow-unaware go-to-goal controller at this cruise duty and heading gain
    # (see policy.apply_prior).  The actor then learns a correction to a controller that
    # already arrives, instead of arriving from scratch.
    prior_cruise: float = 0.0
    prior_gain: float = 1.0
    # Floor on each thruster's residual (-1 = none): the executed action is
    # clip(prior + max(residual, floor)), so neither thruster runs more than -floor below
    # the prior's duty (a positive floor: at least floor above it), and a residual policy
    # cannot idle where the prior moves (every learned policy idled in weak water without
    # one: docs/generalisation.md).  It steers by adding thrust on one side.  The buffer
    # keeps the actor's own output; the critic learns that outputs below the floor act as it.
    residual_floor: float = -1.0
    # Progress shield (0 = off; needs a floor): the floor applies only where the velocity made
    # good toward the goal, as the observation shows it (surge plus measured flow, onto the
    # goal's bearing), is below this speed in m/s.  Where the current carries the boat at
    # least this fast toward the goal the residual is free, so it can still ride the current
    # at low thrust; where it stalls it cannot idle.  A test-time safety layer as much as a
    # training choice: it needs no retraining of a residual policy (policy.apply_prior).
    shield_speed: float = 0.0
    # Chart-aware shield (0 = off; needs a shield and the chart channel): the shield also lets
    # go wherever a dry cell of the observation's chart lies within this many metres of the
    # boat, so it never pushes the boat on along the prior beside a cylinder or a shore; there
    # the policy acts as trained (the chart-blind shield's pushes hit cylinders:
    # docs/generalisation.md, stage 4).
    shield_clearance: float = 0.0
    # Chart-aware prior (0 = off; needs a prior and the chart channel): within this many metres
    # of a dry cell of the observation's chart that lies toward the goal, the go-to-goal prior
    # steers along the land and away from it instead of straight at the goal
    # (controllers.steer_around_land).  The residual and the shield's floor are then taken
    # from the steered prior, so a pushed or a free boat skirts cylinders and shores alike
    # (the generalists' Table I losses were collisions at full way on, not idling beside land:
    # docs/generalisation.md, stage 4d).
    prior_avoid: float = 0.0
    # Keep way on near land (0 = off; needs a shield and the chart channel): the shield's floor
    # also applies wherever a dry cell of the chart lies within this many metres, whatever the
    # speed made good, so a boat beside a shore or the domain edge cannot idle and be carried
    # along it and out (stage 4d's exits: made good above the shield speed, thrust near zero,
    # 0-1 m from the edge).  With prior_avoid the floor is the steered prior's, away from land.
    shield_near_land: float = 0.0
    # Proportional shield (0 = off; needs a shield): where the shield applies, its floor rises
    # by this many duty units per m/s that the speed made good falls short of shield_speed, so
    # a boat held back by a current gets the thrust to stem it (the prior's cruise alone makes
    # ~0.4 m/s through the water, and the generalists timed out on upstream legs of the 0.5 m/s
    # wakes: docs/generalisation.md, stage 4d).
    shield_gain: float = 0.0
    # The floor where the boat is set onto land (0 = off; needs a shield and the chart channel):
    # within this many metres of dry cells of the chart the floor also applies, whatever the
    # speed made good, while the velocity over ground points toward them
    # (observation.set_onshore).  Unlike shield_near_land a boat sliding along or away from land
    # stays free (stage 4e's reading of the double wake's exits: astern thrust at 0.4-0.6 m/s
    # made good, 0-1 m inside the edge, sliding out).
    shield_onshore: float = 0.0
    # Full way on where the boat is set onto land (needs shield_onshore): on those rows the residual is set
    # aside and the prior's action (steered, crabbed, ahead-only as configured) is scaled until its stronger
    # thruster runs at full duty, so the prior's heading is kept and the boat gets all the thrust there is to
    # stem the set.  A raised floor on both thrusters does not: it saturates them and loses the heading
    # (stage 18's Table I grid exits at the east edge: ~5 N of 20 while the 0.5-0.6 m/s inflow set the boat
    # 15 m east in 40 steps; docs/generalisation.md, stage 19).
    shield_onshore_full: bool = False
    # Deadline-aware shield (0 = off; in (0, 1]; needs a shield and the time left in the state):
    # the shield speed rises to the distance to the steer point / (this fraction x the time left,
    # s), the speed that arrives with (1 - fraction) of the remaining time to spare.  A boat
    # behind that schedule is shielded, and with shield_gain its floor keeps rising as it falls
    # further behind, which a fixed shield speed cannot do: the shipped policy's benchmark
    # time-outs held the proportional shield's equilibrium (0.17 m/s made good at 11.7 N of 20)
    # on upstream legs and ended 25 m short (docs/generalisation.md, end of stage 7).  The time
    # is the policy's deadline (Policy.deadline_s: its step budget unless a node sets another).
    shield_deadline: float = 0.0
    # The deadline against the current only (needs shield_deadline): the schedule applies only
    # where the measured current at the vessel has a component against the goal direction, so a
    # boat drifting cheaply with a following current keeps its drift (stage 8: the schedule at
    # f = 0.6 cost the single wake's following-current crossings 11 % more impulse).
    shield_deadline_upstream: bool = False
    # Upstream shield speed (0 = off; needs a shield): where the measured current at the vessel has a
    # component against the goal direction the shield speed is at least this many m/s.  Under the
    # vessel's linear surge damping the impulse over a leg is c_s x the distance through the water,
    # which against a current c at water speed u is D u / (u - c): it falls as u rises, so loitering
    # against a current is what costs (the benchmark's random layouts: 1.7x A*'s time at 0.67x its
    # thrust, docs/generalisation.md, stage 10).
    shield_upstream_speed: float = 0.0
    # Upstream shield speed in open water only (0 = everywhere; needs an upstream speed and the chart
    # channel): it holds only where no dry cell of the chart lies within this many metres.  Pushed
    # toward the goal at full duty beside a coast, a boat starting there against the current is set
    # onto it within seconds (docs/generalisation.md, stage 10c).
    shield_upstream_clearance: float = 0.0
    # Governor (0 = off; needs a prior): wherever the speed made good is above this many m/s the
    # residual is capped at 0, so no thruster runs above the (steered) prior's duty.  With a
    # following current a faster boat pays more impulse per metre over ground, and the shielded
    # generalists' extra impulse over the shipped policy was a near-full-duty sprint over the
    # last 120 m (docs/generalisation.md, stage 4e).
    governor_speed: float = 0.0
    # Governor in open water only (0 = everywhere; needs a governor and the chart channel): the
    # governor acts only where no dry cell of the chart lies within this many metres (a sprint
    # past a cylinder can outrun a vortex; the governor's extra failures were collisions).
    governor_clearance: float = 0.0
    # Ahead only in open water (0 = off; needs the chart channel): beyond this many metres of every
    # dry cell of the chart neither thruster runs astern (the executed action is clipped at 0).
    # Astern thrust while under way forward pays twice, for the thrust and for the way it takes
    # off; the shipped policy spent 5.9 % of its impulse astern on the quarter-inflow single wake's
    # crossings, where A* spends 0.2 % (scripts/impulse_breakdown.py, stage 10).  Near land astern
    # stays: it is the brake.
    ahead_only_clearance: float = 0.0
    # Crabbing prior (0 = off; needs a prior): the prior steers the heading that holds the goal bearing
    # over ground in the measured current, assuming a water speed of at least this many m/s
    # (controllers.crab_toward_goal), instead of pointing the bow at the goal.  The vessel has no sway:
    # bow on the goal in a cross-current, it is set off the line and closes on a curve, and the damping
    # charges the longer path through the water.  On the single wake's random layouts the shipped
    # policy flew 1.2x A*'s steps over a 1.05x ground path (scripts/impulse_breakdown.py, stage 13).
    prior_crab: float = 0.0
    # The crab against the current too (needs prior_crab): false holds it only where the measured current
    # has no component against the goal direction.  On stage 13's tuning episodes the crab paid on the
    # wakes' crossings (4.5 % less impulse) and cost on the upstream legs (1.5 % more).
    prior_crab_upstream: bool = True
    # Pace with a weak current behind (0 = off; a fraction in (0, 1]; needs a shield and the time left in the
    # state): on rows whose measured current is weaker than shield_pace_current m/s and has no component against
    # the goal direction, the shield speed is at least the distance to the steer point / (this fraction x the
    # time left), and where the speed made good is already above that pace (and, with shield_pace_clearance > 0,
    # no dry chart cell lies within that many metres) the residual and the prior's cruise are set aside: the
    # boat only steers (the prior at zero cruise, ahead only) and the current carries it.  A fixed shield speed
    # holds a boat in a weak following current at about A*'s pace, and under the linear surge damping the
    # impulse is c_s x the distance through the water, which a slower crossing shortens: the half- and
    # quarter-inflow wakes' legs cost 0.79-1.05x A*'s where the oracle needs 0.05-0.83x
    # (docs/training/stage7/energy_bound.md, docs/energy_target.md).  The pace keeps the deadline: a boat behind
    # it is shielded, and the pace rises as the time runs out.
    shield_pace: float = 0.0
    shield_pace_current: float = 0.3
    shield_pace_clearance: float = 0.0
    # The pace's distance is the chart route's remaining length (the observation's "route_remaining": a policy
    # whose env.observation.route_remaining is on) instead of the distance to the steer point.  Around land the
    # steer point is the route's next waypoint, at most route_lookahead m away, so the pace read a crossing as
    # nearly done and the boat drifted on a weak current (stage 20's MET time-out,
    # docs/training/stage20/met_failures/).  Only the pace reads it; the deadline shield keeps the steer point.
    shield_pace_route: bool = False

    def __post_init__(self):
        if not -1.0 <= self.residual_floor <= 1.0:
            raise ValueError(f"SACConfig.residual_floor must be in [-1, 1], got {self.residual_floor!r}")
        if self.shield_speed < 0 or (self.shield_speed > 0 and self.residual_floor <= -1.0):
            raise ValueError("SACConfig.shield_speed must be >= 0 and needs a residual_floor above -1, "
                             f"got shield_speed={self.shield_speed!r}, residual_floor={self.residual_floor!r}")
        # the shield's refinements need a shield; the chart-aware ones need a policy that observes the chart
        needs = {"shield_clearance": "shield_speed", "shield_near_land": "shield_speed", "shield_gain": "shield_speed",
                 "shield_onshore": "shield_speed", "prior_avoid": "prior_cruise", "governor_speed": "prior_cruise",
                 "governor_clearance": "governor_speed", "shield_deadline": "shield_speed",
                 "shield_upstream_speed": "shield_speed", "shield_upstream_clearance": "shield_upstream_speed",
                 "prior_crab": "prior_cruise", "shield_pace": "shield_speed", "shield_pace_clearance": "shield_pace"}
        for name, base in needs.items():
            value = getattr(self, name)
            if value < 0 or (value > 0 and not getattr(self, base) > 0):
                raise ValueError(f"SACConfig.{name} must be >= 0 and needs a {base} above 0, "
                                 f"got {name}={value!r}, {base}={getattr(self, base)!r}")
        if not self.prior_crab_upstream and not self.prior_crab > 0:
            raise ValueError("SACConfig.prior_crab_upstream false (the crab off upstream) needs a prior_crab above 0")
        if self.shield_onshore_full and not self.shield_onshore > 0:
            raise ValueError("SACConfig.shield_onshore_full (full way on where set onto land) needs a shield_onshore "
                             "above 0")
        if self.shield_deadline > 1.0:
            raise ValueError("SACConfig.shield_deadline is a fraction of the time left in (0, 1], "
                             f"got {self.shield_deadline!r}")
        if self.shield_deadline_upstream and not self.shield_deadline > 0:
            raise ValueError("SACConfig.shield_deadline_upstream needs a shield_deadline above 0")
        if self.shield_deadline > 0 and self.state_dim <= STATE_DIM:
            raise ValueError("SACConfig.shield_deadline needs the time left in the state: a policy that observes it "
                             f"(env.observation.time_left: true), got state_dim={self.state_dim}")
        if self.shield_pace > 1.0:
            raise ValueError("SACConfig.shield_pace is a fraction of the time left in (0, 1], "
                             f"got {self.shield_pace!r}")
        if self.shield_pace > 0 and self.state_dim <= STATE_DIM:
            raise ValueError("SACConfig.shield_pace needs the time left in the state: a policy that observes it "
                             f"(env.observation.time_left: true), got state_dim={self.state_dim}")
        if self.shield_pace_route and not self.shield_pace > 0:
            raise ValueError("SACConfig.shield_pace_route (the pace on the route's remaining length) needs a "
                             "shield_pace above 0")
        if not self.shield_pace_current > 0:
            raise ValueError(f"SACConfig.shield_pace_current must be > 0 m/s, got {self.shield_pace_current!r}")
        if self.ahead_only_clearance < 0:
            raise ValueError(f"SACConfig.ahead_only_clearance must be >= 0, got {self.ahead_only_clearance!r}")
        for name in ("shield_clearance", "shield_near_land", "shield_onshore", "prior_avoid", "governor_clearance",
                     "ahead_only_clearance", "shield_upstream_clearance", "shield_pace_clearance"):
            if getattr(self, name) > 0 and self.grid_channels <= GRID_CHANNELS:
                raise ValueError(f"SACConfig.{name} needs the chart channel: a policy that observes the chart "
                                 f"(env.observation.chart: true), got grid_channels={self.grid_channels}")

    def as_dict(self):
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d

    @classmethod
    def from_dict(cls, d):
        d = dict(d)
        d["channels"] = tuple(d.get("channels", (16, 32)))
        return cls(**d)


class GridEncoder(nn.Module):
    def __init__(self, cfg: SACConfig):
        super().__init__()
        layers, c_in = [], cfg.grid_channels
        for c in cfg.channels:
            layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1), nn.ReLU()]
            c_in = c
        self.conv = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(4), nn.Flatten())
        self.fc = nn.Sequential(nn.Linear(c_in * 16, cfg.feature_dim), nn.LayerNorm(cfg.feature_dim), nn.Tanh())

    def forward(self, grid):
        return self.fc(self.conv(grid))


def mlp(n_in, n_out, hidden):
    return nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, n_out))


class Actor(nn.Module):
    def __init__(self, cfg: SACConfig):
        super().__init__()
        self.net = mlp(cfg.feature_dim + cfg.state_dim, 2 * cfg.action_dim, cfg.hidden)

    def forward(self, feat, state):
        mu, log_std = self.net(torch.cat([feat, state], -1)).chunk(2, -1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1)
        return mu, log_std

    def sample(self, feat, state):
        mu, log_std = self(feat, state)
        std = log_std.exp()
        u = mu + std * torch.randn_like(mu)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mu) / std) ** 2 - log_std - 0.5 * np.log(2 * np.pi)).sum(-1)
        logp = logp - torch.log(1 - a * a + 1e-6).sum(-1)
        return a, logp, torch.tanh(mu)


class Critic(nn.Module):
    def __init__(self, cfg: SACConfig):
        super().__init__()
        n = cfg.feature_dim + cfg.state_dim + cfg.action_dim
        self.q1 = mlp(n, 1, cfg.hidden)
        self.q2 = mlp(n, 1, cfg.hidden)

    def forward(self, feat, state, action):
        x = torch.cat([feat, state, action], -1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


class ReplayBuffer:
    def __init__(self, cfg: SACConfig, seed: int = 0):
        n, N = cfg.buffer_size, cfg.grid_size
        self.grid = np.zeros((n, cfg.grid_channels, N, N), np.float16)
        self.next_grid = np.zeros_like(self.grid)
        self.state = np.zeros((n, cfg.state_dim), np.float32)
        self.next_state = np.zeros_like(self.state)
        self.action = np.zeros((n, cfg.action_dim), np.float32)
        self.reward = np.zeros(n, np.float32)
        self.done = np.zeros(n, np.float32)
        self.size, self.ptr, self.capacity = 0, 0, n
        self.rng = np.random.default_rng(seed)

    def add(self, obs, action, reward, next_obs, terminated):
        k = len(reward)
        idx = (self.ptr + np.arange(k)) % self.capacity
        self.grid[idx] = obs["grid"]
        self.state[idx] = obs["state"]
        self.next_grid[idx] = next_obs["grid"]
        self.next_state[idx] = next_obs["state"]
        self.action[idx] = action
        self.reward[idx] = reward
        self.done[idx] = terminated
        self.ptr = (self.ptr + k) % self.capacity
        self.size = min(self.size + k, self.capacity)

    def sample(self, batch_size):
        i = self.rng.integers(0, self.size, batch_size)
        t = lambda a: torch.from_numpy(np.asarray(a, dtype=np.float32))
        return (t(self.grid[i]), t(self.state[i]), t(self.action[i]), t(self.reward[i]),
                t(self.next_grid[i]), t(self.next_state[i]), t(self.done[i]))


class SAC(nn.Module):
    """The algorithm: owns the networks, optimisers and the update rule."""

    def __init__(self, cfg: SACConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = GridEncoder(cfg)
        self.actor = Actor(cfg)
        self.critic = Critic(cfg)
        self.encoder_target = copy.deepcopy(self.encoder).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.tensor(float(np.log(cfg.init_alpha))))
        self.target_entropy = -float(cfg.action_dim)
        self.q_opt = torch.optim.Adam(list(self.encoder.parameters()) + list(self.critic.parameters()), lr=cfg.lr)
        self.pi_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr)
        self.a_opt = torch.optim.Adam([self.log_alpha], lr=cfg.lr)

    @torch.no_grad()
    def _soft_update_targets(self):
        for net, tgt in ((self.encoder, self.encoder_target), (self.critic, self.critic_target)):
            for p, pt in zip(net.parameters(), tgt.parameters()):
                pt.lerp_(p, self.cfg.tau)

    @torch.no_grad()
    def act(self, grid, state, deterministic=False):
        feat = self.encoder(grid)
        a, _, a_det = self.actor.sample(feat, state)
        return a_det if deterministic else a

    def update(self, batch):
        """One SAC step: the critic (and through it the encoder), then the actor and the temperature
        on the critic's features detached (the actor's loss must not reshape the features)."""
        g, s, a, r, g2, s2, d = batch
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            f2_online = self.encoder(g2)
            a2, logp2, _ = self.actor.sample(f2_online, s2)
            f2 = self.encoder_target(g2)
            q1t, q2t = self.critic_target(f2, s2, a2)
            y = r + self.cfg.gamma * (1 - d) * (torch.min(q1t, q2t) - alpha * logp2)
        feat = self.encoder(g)
        q1, q2 = self.critic(feat, s, a)
        q_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.q_opt.zero_grad(set_to_none=True)
        q_loss.backward()
        self.q_opt.step()

        feat_d = feat.detach()
        a_pi, logp, _ = self.actor.sample(feat_d, s)
        q1p, q2p = self.critic(feat_d, s, a_pi)
        pi_loss = (alpha * logp - torch.min(q1p, q2p)).mean()
        self.pi_opt.zero_grad(set_to_none=True)
        pi_loss.backward()
        self.pi_opt.step()

        a_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.a_opt.zero_grad(set_to_none=True)
        a_loss.backward()
        self.a_opt.step()

        self._soft_update_targets()
        return {"q_loss": q_loss.item(), "pi_loss": pi_loss.item(), "alpha": alpha.item(),
                "q_mean": q1.mean().item(), "entropy": -logp.mean().item()}


def widen_state_dict(state: dict, agent: SAC) -> tuple[dict, bool]:
    """A saved agent's weights fitted to ``agent``'s wider inputs; returns (state, widened).

    A policy that gains observation inputs (grid channels, state entries) starts
    from an older one exactly: the new inputs get zero weights, so the networks
    compute what they computed before until training moves those weights.  Grid
    channels are appended to the first conv; state entries are inserted after
    the old state entries of each first linear layer (feature | state | action).
    Only growth is supported.
    """
    ours = agent.state_dict()
    out, widened = {}, False
    fd = agent.cfg.feature_dim
    for k, v in state.items():
        want = ours.get(k)
        if want is None or tuple(v.shape) == tuple(want.shape):
            out[k] = v
            continue
        if v.ndim == 4 and k.endswith("conv.0.weight") and v.shape[1] < want.shape[1]:
            pad = torch.zeros((v.shape[0], want.shape[1] - v.shape[1]) + tuple(v.shape[2:]), dtype=v.dtype)
            out[k] = torch.cat([v, pad], 1)
        elif v.ndim == 2 and k.endswith(".0.weight") and v.shape[0] == want.shape[0] and v.shape[1] < want.shape[1]:
            extra = want.shape[1] - v.shape[1]
            old_state = agent.cfg.state_dim - extra
            cut = fd + old_state
            out[k] = torch.cat([v[:, :cut], torch.zeros((v.shape[0], extra), dtype=v.dtype), v[:, cut:]], 1)
        else:
            raise ValueError(f"cannot fit saved weights {k} {tuple(v.shape)} to {tuple(want.shape)}")
        widened = True
    return out, widened
