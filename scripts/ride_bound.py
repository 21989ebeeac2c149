"""How much would riding a predicted drift save? The shipped policy behind a diagnosis controller that cuts the
thrust wherever a drift, as a predictor foresees it, would bring the boat nearer the goal.

    python scripts/ride_bound.py [--cells-first 2990000 --cells-count 10 --episodes-per-world 6]
        [--case double_gyre/random --first 5550 --episodes 20] [--predictor persist fit local frozen]
        [--horizon 240] [--weave-duty D | --heading-weave DEG] [--reference-records R] [--json F]
    python scripts/ride_bound.py --render F.json ... [--reference-records R]

docs/energy_target.md section 5 measures how well a boat could predict a drift (a weave and a linear fit take it
most of the way to the true local gradient on the double gyre and the family's cells worlds). This script asks
what such a prediction would be worth: every ``--every`` steps (5 s) the controller predicts each boat's drift
over ``--horizon`` s from where it is now, with

- ``persist``: the current measured at the boat, held;
- ``fit``: the linear field fitted to the boat's own measurement window (``drift_predictability.fit_field``: the
  current and the gradient it resolves, from the samples the reconstruction holds; the policy's track, no weave);
- ``memory``: the same fit over a longer memory of the boat's track (``--memory`` s of its measurements, kept by
  this controller: the reconstruction's window holds 27.5 s);
- ``turn``: the window's along-track derivative of the current completed by assumption into a full gradient:
  divergence-free and without shear strain (a locally solid-body turn plus normal strain), so the rotation is
  twice the rate at which the cross-track current turns along the track (:func:`turn_gradient`);
- ``local``: the true current and its gradient at the boat (a linear field: what a weave and a linear fit would
  have to approach; section 6 of energy_target.md finds the weaves tried do not);
- ``frozen``: the whole true field as it is now (a perfect map of the present current);

(``--weave-duty D`` adds a differential thrust of duty D swung with ``--weave-period`` while the boat is not riding,
so that its window spreads across the track and the fit resolves the rotation; ``--heading-weave DEG`` instead
turns the goal offset the policy sees by up to DEG with ``--heading-period``, a heading law: section 5's weave,
flown);

and lets the current carry the boat (zero thrust) until the next decision where the predicted path comes more
than ``--margin`` m nearer the goal than the boat is, stays on charted water, and leaves the time to cover the
remaining distance at ``--cruise`` m/s after the horizon. Elsewhere the shipped policy flies as it does.
The predictors read the simulator's true flow (local, frozen): this bounds a controller, it is not one, and is
not a candidate for shipping. Reported per set: episodes reached, and over the episodes both the shipped policy
and the variant reached the impulse ratio (mean of the variant's over the shipped policy's, and the median per
episode), the steps ratio, and the fraction of steps spent riding. Deterministic (seeded episodes).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from drift_predictability import fit_field   # the sibling scripts
from energy_bound import cli_cases

PREDICTORS = ("persist", "fit", "memory", "turn", "local", "frozen")


def predicted_paths(velocity, p0, horizon: float, dt: float, water=None) -> tuple[np.ndarray, np.ndarray]:
    """Drift paths from ``p0`` (B, 2) under ``velocity(q (B, 2)) -> (B, 2)`` (midpoint RK2, ``horizon`` s in
    steps of ``dt``): the positions (steps + 1, B, 2), and a mask (B,) of the rows whose path stayed finite and
    (with ``water``, a function (x, y, rows) -> bool of the finite rows' positions and indices) on water; a row
    that fails stays where it failed."""
    q = np.asarray(p0, dtype=float).copy()
    path = [q.copy()]
    ok = np.ones(len(q), dtype=bool)
    for _ in range(int(round(horizon / dt))):
        k1 = velocity(q)
        k2 = velocity(q + 0.5 * dt * k1)
        nxt = q + dt * k2
        good = np.all(np.isfinite(nxt), axis=1)
        if water is not None and good.any():
            wet = np.zeros(len(q), dtype=bool)
            wet[good] = water(nxt[good, 0], nxt[good, 1], np.flatnonzero(good))
            good &= wet
        ok &= good
        q = np.where(ok[:, None], nxt, q)
        path.append(q.copy())
    return np.array(path), ok


def _linear(c0, G, p0):
    """The linear fields c0 + G (q - p0), one per row (c0 (B, 2), G (B, 2, 2), p0 (B, 2)), as a velocity(q)."""
    return lambda q: c0 + np.einsum("bij,bj->bi", G, q - p0)


def turn_gradient(positions, currents) -> tuple[np.ndarray, np.ndarray]:
    """(current at the window's last position, gradient G (2, 2), G[i, j] = d c_i / d x_j) from a window that
    resolves only its along-track derivative: with s along the window's principal direction and n across it,
    dc_s/ds and dc_n/ds are fitted; the flow is taken divergence-free (dc_n/dn = -dc_s/ds) and free of shear strain
    (dc_s/dn = -dc_n/ds), which fixes the rest."""
    X = np.asarray(positions, dtype=float)
    C = np.asarray(currents, dtype=float)
    m, cm = X.mean(axis=0), C.mean(axis=0)
    _, _, vt = np.linalg.svd(X - m, full_matrices=False)
    e_s = vt[0]
    e_n = np.array([-e_s[1], e_s[0]])
    s_ = (X - m) @ e_s
    var = float(s_ @ s_)
    dcds = ((C - cm).T @ s_) / var if var > 0 else np.zeros(2)      # d c / d s, world components
    a, b = float(e_s @ dcds), float(e_n @ dcds)                       # dc_s/ds, dc_n/ds
    R = np.stack([e_s, e_n], axis=1)                                   # track frame -> world
    G = R @ np.array([[a, -b], [b, -a]]) @ R.T
    return cm + G @ (X[-1] - m), G


def ride_rows(path, ok, goal, time_left, horizon: float, margin: float, cruise: float) -> np.ndarray:
    """Rows (B,) that should ride: the predicted path (steps + 1, B, 2) comes more than ``margin`` m nearer the
    goal (B, 2) than its start, stays valid (``ok``), and the time left (s) covers the horizon plus the closest
    point's distance at ``cruise`` m/s."""
    d = np.hypot(*(path - goal[None]).transpose(2, 0, 1))          # (steps + 1, B)
    best = d.min(axis=0)
    return ok & (d[0] - best > margin) & (time_left - horizon >= best / cruise)


class RideController:
    """The shipped policy with the thrust cut wherever the predicted drift pays (module docstring)."""

    def __init__(self, policy, predictor: str, horizon: float = 240.0, every: int = 10, margin: float = 10.0,
                 cruise: float = 0.8, weave: tuple = (0.0, 24.0), heading_weave: tuple = (0.0, 60.0),
                 memory: float = 120.0):
        if predictor not in PREDICTORS:
            raise ValueError(f"predictor must be one of {PREDICTORS}, got {predictor!r}")
        self.policy, self.predictor = policy, predictor
        self.horizon, self.every, self.margin, self.cruise = float(horizon), int(every), float(margin), float(cruise)
        self.weave_duty, self.weave_period = float(weave[0]), float(weave[1])
        self.heading_amp, self.heading_period = np.radians(float(heading_weave[0])), float(heading_weave[1])
        self.memory = float(memory)
        self.deadline_s = policy.deadline_s
        self.name = f"{policy.name}+ride_{predictor}" + (f"+weave{self.weave_duty:g}" if self.weave_duty > 0 else "")

    def reset(self, core, idx) -> None:
        self.core = core
        self.riding = np.zeros(core.n, dtype=bool)
        self.ride_steps = np.zeros(core.n, dtype=np.int64)
        self.calls = 0
        self.track = []            # (positions (n, 2), measured currents (n, 2)) per step, for ``memory``

    def _velocity(self, t):
        core, n = self.core, self.core.n
        idx = np.arange(n)
        if self.predictor == "persist":
            c0 = core.flow_measured.copy()
            return lambda q: c0
        if self.predictor == "frozen":
            return lambda q: core.sample_flow(q[:, 0], q[:, 1], t, idx)
        p0 = np.stack([core.state.x, core.state.y], axis=1)
        if self.predictor in ("turn", "fit", "memory"):
            c0, G = np.zeros((n, 2)), np.zeros((n, 2, 2))
            for b in range(n):
                pos, val = self._samples(b)
                if len(pos) >= 3:
                    c0[b], G[b] = self._estimate(pos, val, p0[b], t[b])
                elif len(pos):
                    c0[b] = val[-1]
            return _linear(c0, G, p0)
        h = 0.5
        c0 = core.sample_flow(p0[:, 0], p0[:, 1], t, idx)
        gx = (core.sample_flow(p0[:, 0] + h, p0[:, 1], t, idx) - core.sample_flow(p0[:, 0] - h, p0[:, 1], t, idx))
        gy = (core.sample_flow(p0[:, 0], p0[:, 1] + h, t, idx) - core.sample_flow(p0[:, 0], p0[:, 1] - h, t, idx))
        G = np.nan_to_num(np.stack([gx, gy], axis=2) / (2 * h))       # G[b, i, j] = d c_i / d x_j
        return _linear(c0, G, p0)

    def _samples(self, b: int):
        """Slot b's measurements for the estimating predictors: the reconstruction's window (turn, fit) or this
        controller's longer record of the episode's track (memory)."""
        if self.predictor != "memory":
            pos, val, _ = self.core.gpr.window(b)
            return pos, val
        # this episode's samples only: a slot's record restarts where its steps do
        keep = max(int(round(self.memory / self.core.cfg.dt)), 3)
        k = min(keep, int(self.core.steps[b]) + 1, len(self.track))
        pos = np.array([step[0][b] for step in self.track[-k:]]) if k else np.zeros((0, 2))
        val = np.array([step[1][b] for step in self.track[-k:]]) if k else np.zeros((0, 2))
        good = np.all(np.isfinite(val), axis=1)
        return pos[good], val[good]

    def _estimate(self, pos, val, p, t):
        """(current at p, gradient (2, 2)) from measurements: the turn assumption or the linear fit."""
        if self.predictor == "turn":
            c_last, G = turn_gradient(pos, val)
            return c_last + G @ (p - pos[-1]), G
        probe = fit_field(pos, val)
        c = probe(p, t)
        return c, np.stack([probe(p + e, t) - c for e in np.eye(2)], axis=1)

    def _water(self):
        core = self.core
        charts = {int(f): core.flow_chart(int(f)) for f in np.unique(core.flow_index)}

        def water(x, y, rows):
            out = np.zeros(len(x), dtype=bool)
            fi = core.flow_index[rows]
            for f, ch in charts.items():
                sel = fi == f
                out[sel] = ch.water_at(x[sel], y[sel])
            return out
        return water

    def _decide(self, deadline_s: float) -> np.ndarray:
        core = self.core
        t = core.time()
        p0 = np.stack([core.state.x, core.state.y], axis=1)
        path, ok = predicted_paths(self._velocity(t), p0, self.horizon, core.cfg.dt, self._water())
        return ride_rows(path, ok, core.goal, deadline_s - (t - core.t0), self.horizon, self.margin, self.cruise)

    def act(self, obs, deterministic: bool = True, deadline_s: float | None = None):
        deadline = self.deadline_s if deadline_s is None else float(deadline_s)
        if self.heading_amp > 0:
            # a heading-law weave: the policy is shown its goal offset (state 0-1, body frame) turned by an angle
            # that swings +-amp with the period, so it steers a sinusoid about the line
            phi = self.heading_amp * np.cos(2 * np.pi * self.core.time() / self.heading_period)
            state = np.array(obs["state"], dtype=np.float32)
            c, s_ = np.cos(phi).astype(np.float32), np.sin(phi).astype(np.float32)
            gx, gy = state[:, 0].copy(), state[:, 1].copy()
            state[:, 0], state[:, 1] = c * gx - s_ * gy, s_ * gx + c * gy
            obs = {**obs, "state": state}
        action = np.array(self.policy.act(obs, deterministic=deterministic, deadline_s=deadline), dtype=np.float32)
        if self.predictor == "memory":
            self.track.append((np.stack([self.core.state.x, self.core.state.y], axis=1).copy(),
                               self.core.flow_measured.copy()))
            self.track = self.track[-int(round(self.memory / self.core.cfg.dt)) - 1:]
        if self.calls % self.every == 0:
            self.riding = self._decide(deadline)
        self.calls += 1
        self.ride_steps += self.riding
        if self.weave_duty > 0:
            # a differential thrust swinging the heading to and fro, so the window spreads across the track
            swing = self.weave_duty * np.sin(2 * np.pi * self.core.time() / self.weave_period)
            action[:, 0] = np.clip(action[:, 0] + swing, -1.0, 1.0)
            action[:, 1] = np.clip(action[:, 1] - swing, -1.0, 1.0)
        action[self.riding] = 0.0
        return action


def compare(base, variant) -> dict:
    """Reached counts and, over the episodes both reached, the impulse and steps ratios (variant / base)."""
    both = [i for i, (a, b) in enumerate(zip(base, variant)) if a["success"] and b["success"]]
    out = {"episodes": len(base), "base_reached": sum(r["success"] for r in base),
           "reached": sum(r["success"] for r in variant), "both": len(both)}
    if both:
        bi = np.array([base[i]["thrust_impulse"] for i in both])
        vi = np.array([variant[i]["thrust_impulse"] for i in both])
        out.update(mean_ratio=float(vi.sum() / bi.sum()), median_ratio=float(np.median(vi / bi)),
                   steps_ratio=float(np.median([variant[i]["steps"] / base[i]["steps"] for i in both])))
    return out


def against_reference(records, reference: dict) -> dict:
    """Over the episodes this controller and the reference (seed -> record) both reached: n, the median impulse
    ratio to the reference's and how many are at or below the issue's 0.85x."""
    rat = [r["thrust_impulse"] / reference[r["seed"]]["thrust_impulse"] for r in records
           if r["success"] and r["seed"] in reference and reference[r["seed"]]["success"]]
    return {"n": len(rat), "median": float(np.median(rat)) if rat else float("nan"),
            "at_target": int(sum(x <= 0.85 for x in rat))}


def add_reference(results: dict, reference) -> None:
    """Each set's ``vs_reference``: its controllers' ratios to the reference records' astar_los episodes of the
    same case and seeds (sets with none are left as they are)."""
    for name, res in results.items():
        case = name.split(" [")[0]          # a set renamed "CASE [tag]" to list beside another run of its case
        ref = {r["seed"]: r for r in reference if r.get("case") == case and r.get("controller") == "astar_los"}
        if ref and "records" in res:
            res["vs_reference"] = {k: against_reference(v, ref) for k, v in res["records"].items()}


def run_set(name, flows, episodes, seed, predictors, args) -> dict:
    from khalasi_policy.evaluate import make_controller
    from khalasi_policy.evaluation import evaluate_controller

    base_ctrl, cfg = make_controller("khalasi")
    base = evaluate_controller(base_ctrl, flows, layout="random", episodes=episodes, seed=seed, config=cfg)
    keep = ("seed", "success", "status", "thrust_impulse", "steps")
    out = {"records": {"shipped": [{k: r[k] for k in keep} for r in base]}}
    for pred in predictors:
        ctrl = RideController(base_ctrl, pred, args.horizon, args.every, args.margin, args.cruise,
                              (args.weave_duty, args.weave_period), (args.heading_weave, args.heading_period),
                              args.memory)
        recs = evaluate_controller(ctrl, flows, layout="random", episodes=episodes, seed=seed, config=cfg)
        row = compare(base, recs)
        steps = np.array([r["steps"] for r in recs], dtype=float)
        row["riding"] = float(ctrl.ride_steps.sum() / max(steps.sum(), 1.0))
        out[pred] = row
        out["records"][pred] = [{k: r[k] for k in keep} for r in recs]
        print(f"{name} / {pred}: {row}", file=sys.stderr)
    return out


def markdown(results: dict) -> str:
    lines = ["| set | predictor | reached (shipped) | both | impulse, mean ratio | median ratio | steps ratio | "
             "riding | vs A*: median (shipped's), at most 0.85x |", "|---|---|---|---:|---:|---:|---:|---:|---|"]
    for name, by in results.items():
        ref = by.get("vs_reference", {})
        for pred, r in by.items():
            if pred in ("records", "vs_reference"):
                continue
            vs = ""
            if pred in ref:
                vs = (f"{ref[pred]['median']:.3f} ({ref['shipped']['median']:.3f}), {ref[pred]['at_target']} "
                      f"({ref['shipped']['at_target']}) of {ref[pred]['n']}")
            lines.append(f"| {name} | {pred} | {r['reached']} of {r['episodes']} ({r['base_reached']}) | {r['both']} "
                         f"| {r.get('mean_ratio', float('nan')):.3f} | {r.get('median_ratio', float('nan')):.3f} | "
                         f"{r.get('steps_ratio', float('nan')):.2f} | {r['riding']:.2f} | {vs} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cells-first", type=int, default=2990000)
    ap.add_argument("--cells-count", type=int, default=10, help="cells worlds (0: none)")
    ap.add_argument("--episodes-per-world", type=int, default=6)
    ap.add_argument("--cells-seed", type=int, default=2990)
    ap.add_argument("--case", action="append", default=[], help="a benchmark case's flow, random layout")
    ap.add_argument("--first", type=int, default=5550, help="the case's episode seed (default 5550: diagnosis)")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--predictor", nargs="+", default=["persist", "local", "frozen"], choices=PREDICTORS)
    ap.add_argument("--horizon", type=float, default=240.0)
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--margin", type=float, default=10.0)
    ap.add_argument("--cruise", type=float, default=0.8)
    ap.add_argument("--weave-duty", type=float, default=0.0,
                    help="a differential thrust of this duty swung sinusoidally while not riding (0: none)")
    ap.add_argument("--weave-period", type=float, default=24.0, help="s, of the swing (default 24)")
    ap.add_argument("--heading-weave", type=float, default=0.0,
                    help="deg: the goal offset the policy sees swung by up to this angle (0: none)")
    ap.add_argument("--heading-period", type=float, default=60.0, help="s, of the heading swing (default 60)")
    ap.add_argument("--memory", type=float, default=120.0, help="s of track the memory predictor fits (default 120)")
    ap.add_argument("--reference-records", type=Path, default=None,
                    help="a benchmark run's records (generalisation_records.json, or a {'records': [...]} file) "
                         "flown at the same seeds: each case's ratios to its astar_los episodes are added")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--render", type=Path, nargs="+", default=None,
                    help="print the table of earlier --json files (with --reference-records), flying nothing")
    args = ap.parse_args(argv)
    if args.horizon <= 0 or args.every < 1 or args.cruise <= 0 or args.episodes < 1:
        ap.error("--horizon and --cruise must be > 0, --every and --episodes >= 1")
    reference = []
    if args.reference_records is not None:
        try:
            reference = json.loads(args.reference_records.read_text())["records"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            print(f"ride_bound: cannot read the reference records {args.reference_records}: {e}", file=sys.stderr)
            return 2
    if args.render:
        results = {}
        try:
            for f in args.render:
                results.update(json.loads(f.read_text()))
        except (OSError, ValueError) as e:
            print(f"ride_bound: cannot render: {e}", file=sys.stderr)
            return 2
        add_reference(results, reference)
        print(markdown(results))
        return 0
    from khalasi_flow_sim import make_flow
    from khalasi_policy.generalisation import build_flow

    results = {}
    if args.cells_count > 0:
        worlds = [make_flow(f"family:{s}:cells") for s in range(args.cells_first, args.cells_first + args.cells_count)]
        results[f"family:{args.cells_first}+:cells"] = run_set(
            "cells", worlds, args.cells_count * args.episodes_per_world, args.cells_seed, args.predictor, args)
    if args.case:
        cases = cli_cases(args.case, "ride_bound")
        if cases is None:
            return 2
        for case in cases:
            results[case.name] = run_set(case.name, build_flow(case), args.episodes, args.first, args.predictor,
                                         args)
    add_reference(results, reference)
    if not results:
        print("ride_bound: nothing to fly (--cells-count 0 and no --case)", file=sys.stderr)
        return 2
    print(f"The shipped policy with the thrust cut where a {args.horizon:g} s drift, as each predictor foresees it, "
          f"comes more than {args.margin:g} m nearer the goal (decided every {args.every} steps); ratios are the "
          "variant's over the shipped policy's on the episodes both reached\n")
    print(markdown(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))    # with every episode's record per controller
    return 0


if __name__ == "__main__":
    sys.exit(main())
