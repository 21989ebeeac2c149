"""The reward: the paper's five terms, and the variants we measure against it.

Per step (batched arrays), with d the distance to the target, a the action,
T_l, T_r the thrust in N and T the max thrust:

* ``target``   +target_bonus when the target is reached;
* ``progress`` paper (``progress_mode="sign"``): +progress_weight if d fell, else
  -progress_weight; ours (``"continuous"``): progress_weight * (d_prev - d) per metre;
* ``thrust``   paper (``thrust_on="action"``): -thrust_weight * ||a||_1; ours
  (``"thrust"``): -thrust_weight * (|T_l| + |T_r|) / (2 T), i.e. charged on
  the thrust actually spent (the paper's affine map spends T/4 at a = 0);
  ``"electrical"``: -thrust_weight * (d_l^2 + d_r^2) / 2 with d the signed motor
  duty, i.e. charged on the electrical energy (V^2/R d^2 per motor).  Under the
  vessel's linear damping, progress is linear in thrust, so a linear charge
  makes full thrust or none optimal (bang-bang, set by whether thrust_weight
  is above the 0.6 m of progress full thrust buys per step); a quadratic
  charge has an interior optimum duty of about 0.29 / thrust_weight;
* ``surf``     R_max - u (R_max - R_min) / U_max when u <= U_max and the vessel
  moves over ground faster than the current carries it (paper), with u the
  thrust measure above; ours pays it whenever thrust is low and d fell (riding
  the current toward the target, zero thrust included, which the paper's speed
  condition excludes), never for lingering, and scales it down (surf_weight);
* ``jitter``   -jitter_weight * ||a - a_prev||_1;
* ``failure``  -failure_penalty on leaving the domain or hitting a cylinder / land
  (the paper has none: leaving was free), and -timeout_penalty on running out of
  steps (0 unless the observation carries the time left, without which a
  time-out is a truncation, not an outcome the policy could see coming);
* ``time``     -time_weight on every step: lingering costs now, where a terminal
  time-out penalty reaches the critic discounted by gamma^(steps left)
  (0.995^1000 = 0.007).  In still water under linear damping the impulse per
  metre does not depend on speed, so the charge buys time with electrical
  energy, not impulse; with the electrical charge w d^2 the undiscounted
  optimum duty is sqrt(time_weight / w).

Presets: ``paper`` (the literal paper reward, unit weights, constants of the
training probe), ``khalasi`` (shipped), ``khalasi_general`` / ``khalasi_brisk``
(the generalist's: a time-out penalised; brisk at a faster cruise), ``khalasi_timed`` (brisk with
a time charge), ``khalasi_impulse`` (the generalist's charged on thrust impulse), ``khalasi_linear`` (the first shipped
policy's), ``naive`` (the RL baseline: khalasi's without the thrust penalty and
the surfing reward).  Each term is returned
separately so it can be summed per episode and logged.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from khalasi_thrusters.vessel import VesselParams, thrust_to_duty

TERMS = ("target", "progress", "thrust", "surf", "jitter", "failure", "time")


@dataclass(frozen=True)
class RewardConfig:
    target_bonus: float = 100.0
    progress_mode: str = "continuous"    # "sign" (paper) | "continuous"
    progress_weight: float = 1.0         # per step (sign) or per metre (continuous)
    thrust_on: str = "thrust"            # "action" (paper) | "thrust" | "electrical"
    thrust_weight: float = 1.0
    surf_weight: float = 0.05
    surf_r_max: float = 1.0
    surf_r_min: float = 0.0
    surf_u_max: float = 0.5              # thrust measure below which surfing pays
    surf_needs_progress: bool = True
    surf_needs_speed: bool = False       # paper: ground speed must exceed the flow speed
    jitter_weight: float = 0.05
    failure_penalty: float = 50.0
    timeout_penalty: float = 0.0
    time_weight: float = 0.0             # per step

    def __post_init__(self):
        if self.progress_mode not in ("sign", "continuous"):
            raise ValueError(f"RewardConfig.progress_mode must be 'sign' or 'continuous', got {self.progress_mode!r}")
        if self.thrust_on not in ("action", "thrust", "electrical"):
            raise ValueError("RewardConfig.thrust_on must be 'action', 'thrust' or 'electrical', "
                             f"got {self.thrust_on!r}")

    def as_dict(self):
        return asdict(self)


PRESETS = {
    # The paper's reward as written: +-1 progress sign, unit weights; the constants
    # C_3 = 0.2, R_max = 0.5, C_4 = 0.1 are those of the training probe.
    "paper": RewardConfig(progress_mode="sign", progress_weight=1.0, thrust_on="action", thrust_weight=0.2,
                          surf_weight=1.0, surf_r_max=0.5, surf_r_min=0.0, surf_u_max=1.0,
                          surf_needs_progress=False, surf_needs_speed=True, jitter_weight=0.1, failure_penalty=0.0),
    # Shipped: electrical (duty-squared) thrust charge at weight 1.4, an interior optimum
    # duty of about 0.2 against the residual policy's 0.35 go-to-goal prior.
    "khalasi": RewardConfig(thrust_on="electrical", thrust_weight=1.4, failure_penalty=200.0),
    # The generalist's: khalasi's, and a time-out is a failure like any other (its
    # observation has the time left, so the deadline is part of the state).
    "khalasi_general": RewardConfig(thrust_on="electrical", thrust_weight=1.4, failure_penalty=200.0,
                                    timeout_penalty=200.0),
    # The generalist at a brisker cruise: the rate-optimal duty ~0.3 / thrust_weight is 0.21 under 1.4
    # (~0.25 m/s through the water: 250 m take longer than an episode has without a helping current) and
    # 0.375 under 0.8 (~0.45 m/s).  In still water the thrust impulse per metre does not depend on speed
    # (linear damping), so the brisker cruise costs electrical energy, not impulse.
    "khalasi_brisk": RewardConfig(thrust_on="electrical", thrust_weight=0.8, failure_penalty=200.0,
                                  timeout_penalty=200.0),
    # Brisk with a time charge of 0.1 per step (stage 4): the stage-3 policies idled short of the goal in
    # weak water, where a cylinder hit costs 200 now and the time-out 200 discounted to nearly nothing;
    # 0.1 makes 1000 steps of lingering cost 100 (about 20 discounted) and puts the undiscounted
    # optimum duty at sqrt(0.1 / 0.8) = 0.35, the prior's cruise.
    "khalasi_timed": RewardConfig(thrust_on="electrical", thrust_weight=0.8, failure_penalty=200.0,
                                  timeout_penalty=200.0, time_weight=0.1),
    # The generalist's with the thrust charge linear in thrust (stage 16): over an arrived episode the progress
    # term sums to the start's distance, so the undiscounted return ranks arrivals by thrust impulse, the reported
    # energy.  0.8 is above the 0.6 break-even, so thrust is a net cost per step in still water (the shield and
    # the deadline keep the boat moving), and it charges ~160 over an episode of ~2000 N s, about what
    # khalasi_general's electrical charge does at the same impulse.
    "khalasi_impulse": RewardConfig(thrust_weight=0.8, failure_penalty=200.0, timeout_penalty=200.0),
    # The first shipped policy's reward (linear thrust charge at 0.5, below the 0.6
    # break-even, so it thrusts at full power; kept to reproduce docs/training/khalasi_v1).
    "khalasi_linear": RewardConfig(thrust_weight=0.5, failure_penalty=200.0),
    # The RL baseline: no thrust penalty, no surfing reward, the failure penalty (50) it
    # was trained with.  Khalasi's is 200 because, under a thrust charge, a smaller one
    # lets drifting out after collecting the progress reward pay more than arriving
    # (docs/code-notes.md).
    "naive": RewardConfig(thrust_weight=0.0, surf_weight=0.0, failure_penalty=50.0),
}


def make_reward(name_or_config) -> RewardConfig:
    if isinstance(name_or_config, RewardConfig):
        return name_or_config
    if isinstance(name_or_config, dict):
        return RewardConfig(**name_or_config)
    if name_or_config not in PRESETS:
        raise ValueError(f"unknown reward preset {name_or_config!r}; expected one of {sorted(PRESETS)}")
    return PRESETS[name_or_config]


@lru_cache(maxsize=8)
def _vessel_with(max_thrust: float) -> VesselParams:
    """The duty map's parameters, built once per thrust limit (reward_terms runs every env step)."""
    return VesselParams(max_thrust=max_thrust)


def reward_terms(cfg: RewardConfig, *, d_prev, d_now, reached, failed, action, prev_action,
                 thrust_left, thrust_right, max_thrust, ground_speed, flow_speed, timed_out=False) -> dict:
    """Each reward term as an array of shape (B,) (see module docstring)."""
    d_prev = np.asarray(d_prev)
    d_now = np.asarray(d_now)
    a = np.asarray(action)
    closer = d_now < d_prev
    out = {"target": np.where(reached, cfg.target_bonus, 0.0)}
    if cfg.progress_mode == "sign":
        out["progress"] = np.where(closer, cfg.progress_weight, -cfg.progress_weight)
    else:
        out["progress"] = cfg.progress_weight * (d_prev - d_now)
    if cfg.thrust_on == "action":
        u = np.abs(a).sum(-1)
    elif cfg.thrust_on == "electrical":
        vessel = _vessel_with(float(max_thrust))
        u = 0.5 * (thrust_to_duty(thrust_left, vessel) ** 2 + thrust_to_duty(thrust_right, vessel) ** 2)
    else:
        u = (np.abs(thrust_left) + np.abs(thrust_right)) / (2.0 * max_thrust)
    out["thrust"] = -cfg.thrust_weight * u
    surfing = u <= cfg.surf_u_max
    if cfg.surf_needs_speed:
        surfing &= np.asarray(ground_speed) > np.asarray(flow_speed) + 1e-9
    if cfg.surf_needs_progress:
        surfing &= closer
    out["surf"] = np.where(surfing, cfg.surf_weight * (cfg.surf_r_max - u * (cfg.surf_r_max - cfg.surf_r_min)
                                                        / cfg.surf_u_max), 0.0)
    out["jitter"] = -cfg.jitter_weight * np.abs(a - np.asarray(prev_action)).sum(-1)
    out["failure"] = np.where(failed, -cfg.failure_penalty, 0.0) - np.where(timed_out, cfg.timeout_penalty, 0.0)
    out["time"] = np.full(d_now.shape, -cfg.time_weight)
    return out
