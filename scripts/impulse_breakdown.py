"""Where a policy's thrust impulse goes: per step, by shield state and by distance to the goal.

    python scripts/impulse_breakdown.py --policy khalasi --policy P.pt --flow double_cylinder --episodes 20
    python scripts/impulse_breakdown.py --policy P.pt --policy astar --case "single_cylinder@0.25U/vertical"

Flies the same seeded episodes (``evaluate_controller``, so episode i has seed ``seed + i``) with each
policy or baseline (``evaluate``'s controller names: ``astar``, ``go_to_goal:0.35``, ...) and, on the
episodes every one reached, splits the thrust impulse (dt (|T_l| + |T_r|), the paper's E) by the remaining
distance to the goal and by whether the action map bound the step: a step is *bound* where the executed
action differs from the one the same networks give with the progress shield, the onshore floor and the
governor off (the chart-aware prior stays: it is the prior, not a bound; a baseline is never bound).
``--case`` takes a generalisation-benchmark case name (its flow, layout and episode seeds).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np
import torch

from khalasi_policy.env import EnvConfig
from khalasi_policy.evaluate import make_controller
from khalasi_policy.evaluation import evaluate_controller
from khalasi_policy.policy import Policy, with_governor, with_shield

#: remaining distance to the goal (m) at which the bins split; the last bin is open
DISTANCE_EDGES = (0.0, 30.0, 60.0, 120.0, 200.0)


def unbound(policy: Policy) -> Policy:
    """The same networks and prior with every bound of the action map off (shield, onshore floor, governor)."""
    return with_governor(with_shield(policy, speed=0.0, floor=-1.0), speed=0.0)


class BoundRecorder:
    """A controller that acts as ``policy`` and records, per call, which rows the action map bound."""

    def __init__(self, policy: Policy):
        # only a residual policy has an action map to bind it
        self.policy, self.free = policy, unbound(policy) if policy.sac_config.prior_cruise else None
        self.bound: list[np.ndarray] = []

    def act(self, obs, deterministic: bool = True) -> np.ndarray:
        action = self.policy.act(obs, deterministic)
        if self.free is not None:
            self.bound.append(np.abs(action - self.free.act(obs, deterministic)).max(axis=1) > 1e-6)
        else:
            self.bound.append(np.zeros(len(action), bool))
        return action


@dataclass
class EpisodeTrace:
    status: str
    thrust_impulse: float        # the env's own count, N s
    impulse: np.ndarray          # per step, N s
    bound: np.ndarray            # per step, bool
    distance: np.ndarray         # to the goal before the step, m
    astern: np.ndarray           # per step, N s of reverse thrust
    opposed: np.ndarray          # per step, N s of |T_l| + |T_r| - |T_l + T_r|
    ground_path: float           # m over ground


def trace_episodes(controller, flow, layout: str, episodes: int, seed: int,
                   config: EnvConfig | None = None) -> list[EpisodeTrace]:
    """Per-step impulse, bound flag and distance to the goal of ``episodes`` seeded episodes.

    ``controller`` is a :class:`Policy` (its own env config unless ``config`` is given; its bound steps are
    recorded) or any other controller (``config`` required; no step is bound).
    """
    rec = None
    if isinstance(controller, Policy):
        cfg = config or controller.env_config
        controller = rec = BoundRecorder(controller)
    elif config is None:
        raise ValueError("a controller that is not a policy needs the env config it is flown under")
    else:
        cfg = config
    records = evaluate_controller(controller, flow, layout, episodes, seed=seed, config=cfg, trajectories=True)
    bound = np.array(rec.bound) if rec else np.zeros((cfg.max_steps, episodes), bool)   # (calls, episodes)
    out = []
    for i, r in enumerate(records):
        tr = np.asarray(r["trajectory"], dtype=float)      # (steps + 1, 4): x, y and the thrusts of the step
        gx, gy = r["goal"]
        steps = len(tr) - 1
        thrust = tr[1:, 2:4]
        out.append(EpisodeTrace(status=r["status"], thrust_impulse=float(r["thrust_impulse"]),
                                impulse=cfg.dt * np.abs(thrust).sum(axis=1), bound=bound[:steps, i],
                                distance=np.hypot(gx - tr[:-1, 0], gy - tr[:-1, 1]),
                                astern=-cfg.dt * np.minimum(thrust, 0.0).sum(axis=1),
                                opposed=cfg.dt * (np.abs(thrust).sum(axis=1) - np.abs(thrust.sum(axis=1))),
                                ground_path=float(np.hypot(*np.diff(tr[:, :2], axis=0).T).sum())))
    return out


def summarise(traces: list[EpisodeTrace], episodes: list[int], edges=DISTANCE_EDGES) -> dict:
    """Means per episode over ``episodes``: impulse, steps, the bound share, and impulse / steps per distance bin.

    Also the impulse's shares spent astern (reverse thrust) and opposed (|T_l| + |T_r| - |T_l + T_r|: thrusters
    working against each other, which turns the boat but moves it nowhere), and the ground path (m).  What is
    left, |T_l + T_r| dt, pays the surge damping over the path through the water (c_s u, linear in speed).
    """
    sel = [traces[i] for i in episodes]
    n = max(len(sel), 1)
    imp = np.concatenate([t.impulse for t in sel]) if sel else np.zeros(0)
    bnd = np.concatenate([t.bound for t in sel]) if sel else np.zeros(0, bool)
    dist = np.concatenate([t.distance for t in sel]) if sel else np.zeros(0)
    which = np.digitize(dist, edges[1:])           # bin k: edges[k] <= d < edges[k + 1], the last open
    total = float(imp.sum())
    astern = sum(float(t.astern.sum()) for t in sel)
    opposed = sum(float(t.opposed.sum()) for t in sel)
    return {"episodes": len(sel), "impulse": total / n, "steps": len(imp) / n,
            "bound_impulse_share": float(imp[bnd].sum()) / total if total else 0.0,
            "bound_step_share": float(bnd.mean()) if len(bnd) else 0.0,
            "astern_share": astern / total if total else 0.0, "opposed_share": opposed / total if total else 0.0,
            "ground_path": sum(t.ground_path for t in sel) / n,
            "bins": [(float(imp[which == k].sum()) / n, int((which == k).sum()) / n) for k in range(len(edges))]}


def markdown(summaries: dict[str, dict], edges=DISTANCE_EDGES) -> str:
    labels = [f"[{lo:g}, {hi:g}) m" for lo, hi in zip(edges[:-1], edges[1:])] + [f">= {edges[-1]:g} m"]
    lines = ["| policy | episodes | impulse (N s) | steps | ground path (m) | bound: impulse | bound: steps | astern "
             "| opposed | " + " | ".join(f"{b} (N s / steps)" for b in labels) + " |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|" + "---:|" * len(labels)]
    for name, s in summaries.items():
        lines.append(f"| {name} | {s['episodes']} | {s['impulse']:.0f} | {s['steps']:.0f} | {s['ground_path']:.0f} | "
                     f"{100 * s['bound_impulse_share']:.1f} % | {100 * s['bound_step_share']:.1f} % | "
                     f"{100 * s['astern_share']:.1f} % | {100 * s['opposed_share']:.1f} % | "
                     + " | ".join(f"{imp:.0f} / {st:.0f}" for imp, st in s["bins"]) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append", required=True,
                    help="a policy name or file, or a baseline (astar, go_to_goal:0.35, ...); repeatable")
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--flow", help="a flow name (make_flow) or NetCDF file (evaluate's load_flow)")
    where.add_argument("--case", help="a generalisation-benchmark case name, e.g. 'double_gyre/random'")
    ap.add_argument("--layout", default="vertical", help="with --flow (default vertical)")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="with --flow: episode i has seed SEED + i (default 0)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    try:
        if args.case:
            from khalasi_policy.generalisation import CASE_TABLE, build_flow
            cases = {c.name: c for c in CASE_TABLE}
            if args.case not in cases:
                ap.error(f"unknown case {args.case!r}; the benchmark's: {', '.join(cases)}")
            case = cases[args.case]
            flow, layout, seed = build_flow(case), case.layout, case.seed
        else:
            from khalasi_policy.evaluate import load_flow
            flow, layout, seed = load_flow(args.flow), args.layout, args.seed
        controllers = {p: make_controller(p) for p in args.policy}
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"impulse_breakdown: {exc}", file=sys.stderr)
        return 2
    traces = {p: trace_episodes(ctl, flow, layout, args.episodes, seed, config=cfg)
              for p, (ctl, cfg) in controllers.items()}
    both = [i for i in range(args.episodes) if all(t[i].status == "reached" for t in traces.values())]
    reached = ", ".join(f"{p} {sum(t.status == 'reached' for t in tr)}" for p, tr in traces.items())
    print(f"{args.case or args.flow} ({layout}, seed {seed}): {len(both)} of {args.episodes} episodes reached by all "
          f"(each: {reached})\n")
    print(markdown({p: summarise(t, both) for p, t in traces.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
