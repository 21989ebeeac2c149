"""Can a boat that senses the current only at its own position tell where a drift will carry it?

    python scripts/drift_predictability.py [--case CASE ...] [--family-first 2900000 --family-count 10]
        [--episodes 30] [--store results/generalisation_n100/chunks.jsonl] [--json F]

The energy oracle rides the gyres' and ocean samples' circulations (docs/energy_target.md section 4: 0.15-0.55x
A*'s impulse, where the policy spends 0.96-0.99x). A controller that wants to ride one must predict, from what it
has measured, where a drift will take it. This study measures how well that prediction can be made, for the
boat's measurement window and for better-informed predictors, on the benchmark's episodes.

Each window: the boat sails the straight start-goal line (the benchmark's A* records: start, goal, start time) at
1 m/s through the water (kinematic: velocity = heading x 1 m/s + current), sampling the current at 0.5 s, for
``--lead`` seconds (default 27.5 and 100: the first full window of 55 samples, and one later on the leg). From the
window's last position p0 and time t0 the boat then drifts (velocity = current) for the horizons H. Predictors of
that drift, integrated by the same RK2 step:

- ``persist``: the last measured current, held constant (what the pace of stages 20-22 assumes).
- ``window``: the reconstruction's mean field (khalasi_gpr's kernel, its default length scales, signal and noise
  std, the window's mean as the prior mean) from the window's 55 samples, frozen at t0: what the policy sees.
- ``fit``: a linear field (current and gradient) fitted to the window by least squares, the directions the window
  does not resolve left out: what the window says of the rotation, nothing on a straight track (``--weave A L``
  sails a sinusoid of amplitude A and wavelength L m about the line instead, to measure what weaving tells).
- ``local``: the true current and its true spatial gradient at p0, at t0 (a linear field): what a boat that had
  measured the full local gradient (weaving across its track) could know. A straight track measures only the
  along-track derivatives; even with the flow divergence-free, the rotation is unobserved.
- ``frozen``: the whole true field at t0, not its future: a map of the current as it is now.

Per case and horizon: the median endpoint error of each predictor over the true drift's length, and, for the
decision a drift-riding controller takes, the *made good* m = |p0 - goal| - |end - goal| (metres the drift brought
the boat toward the goal): on the windows where the true drift makes good more than 10 m or loses more than 10 m,
the fraction whose predicted m has the right sign; and of the windows where a predictor says the drift makes good
more than 10 m (where a controller would let the current carry it), the fraction where it truly makes good.
Deterministic (the fixed points below are drawn with --seed); diagnosis, not a selection. A second table: how
fast the current at a fixed point changes with time (the ocean samples' records are compressed by the paper's rescaling:
``params["dt_record"]`` s of simulated time per record step).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from coast_worlds import peak_worlds
from energy_bound import cli_cases, stored_records

DT = 0.5                                  # s, the control step and the sensor's sample interval
WINDOW = 55                               # samples in the policy's reconstruction window
HORIZONS = (30.0, 60.0, 120.0, 240.0)     # s of drift
PREDICTORS = ("persist", "window", "fit", "local", "frozen")
DECISIVE = 10.0                           # m made good (or lost) for a window to count in the decision score
DEFAULT_CASES = ("double_gyre/random", "quad_gyre/random", "met_arctic20km_2017-02/random",
                 "noaa_rtofs_washington_2024-10/random", "single_cylinder/random")


def _inside(bounds, p) -> bool:
    x0, x1, y0, y1 = bounds
    return bool(x0 <= p[0] <= x1 and y0 <= p[1] <= y1)


def _current(flow, p, t) -> np.ndarray:
    u, v = flow.velocity(np.array([p[0]]), np.array([p[1]]), float(t))
    return np.array([float(np.asarray(u).ravel()[0]), float(np.asarray(v).ravel()[0])])


def sail(flow, start, goal, t0: float, seconds: float, speed: float = 1.0, weave: tuple = (0.0, 60.0)):
    """The track's samples: (positions (n, 2), currents (n, 2), end time), or None where the boat arrives, leaves
    the domain or meets land (a NaN current) before ``seconds``.  The boat heads for the goal; with ``weave`` =
    (amplitude, wavelength) m its heading swings so that in still water it would trace a sinusoid of that
    amplitude about the line (heading offset atan(2 pi A / L cos(2 pi s / L)) at s m sailed toward the goal)."""
    amp, wavelength = float(weave[0]), float(weave[1])
    p, t, s = np.asarray(start, dtype=float).copy(), float(t0), 0.0
    goal = np.asarray(goal, dtype=float)
    ps, cs = [], []
    for _ in range(int(round(seconds / DT))):
        c = _current(flow, p, t)
        d = goal - p
        dist = float(np.hypot(*d))
        if not np.all(np.isfinite(c)) or dist < 5.0 or not _inside(flow.bounds, p):
            return None
        ps.append(p.copy())
        cs.append(c)
        off = np.arctan(2 * np.pi * amp / wavelength * np.cos(2 * np.pi * s / wavelength)) if amp > 0 else 0.0
        e = d / dist
        heading = np.array([e[0] * np.cos(off) - e[1] * np.sin(off), e[0] * np.sin(off) + e[1] * np.cos(off)])
        p = p + DT * (speed * heading + c)
        s += DT * speed * np.cos(off)
        t += DT
    return np.array(ps), np.array(cs), t - DT


def weave_path_factor(amp: float, wavelength: float, n: int = 4096) -> float:
    """Water path sailed per metre made toward the goal under ``sail``'s weave (1 for a straight track)."""
    if not amp > 0:
        return 1.0
    phase = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return float(np.mean(np.sqrt(1.0 + (2 * np.pi * amp / wavelength * np.cos(phase)) ** 2)))


def fit_field(positions, currents, rcond: float = 0.05):
    """A linear field c = a + G (p - m) fitted to the window by least squares (m the window's mean position), the
    position directions the window spreads over less than ``rcond`` of its widest left out: on a straight track
    the cross-track gradient, and so the rotation."""
    X = np.asarray(positions, dtype=float)
    C = np.asarray(currents, dtype=float)
    m, cm = X.mean(axis=0), C.mean(axis=0)
    coef, *_ = np.linalg.lstsq(X - m, C - cm, rcond=rcond)
    G = coef.T                                     # G[i, j] = d current_i / d coordinate j
    return lambda p, t: cm + G @ (np.asarray(p) - m)


def drift(field, p0, t0: float, horizons=HORIZONS, bounds=None) -> np.ndarray:
    """Endpoints (len(horizons), 2) of a drift ``p' = field(p, t)`` from ``p0`` at ``t0`` (midpoint RK2, step DT);
    a drift that leaves ``bounds`` or meets a NaN stays where it was (the boat is out of the water's record)."""
    p, t, out = np.asarray(p0, dtype=float).copy(), float(t0), []
    stuck = False
    for h in horizons:
        while t < t0 + h - 1e-9:
            if not stuck:
                k1 = field(p, t)
                mid = p + 0.5 * DT * k1
                k2 = field(mid, t + 0.5 * DT)
                nxt = p + DT * k2
                if not (np.all(np.isfinite(nxt)) and (bounds is None or _inside(bounds, nxt))):
                    stuck = True
                else:
                    p = nxt
            t += DT
        out.append(p.copy())
    return np.array(out)


def window_field(positions, currents, length_scale, signal_std, noise_std):
    """The reconstruction's posterior mean as a function of position: per component an RBF GP with the window's
    mean as the prior mean (khalasi_gpr.reconstructor's model, evaluated at any point instead of a grid)."""
    X = np.asarray(positions, dtype=float)
    mean = currents.mean(axis=0)
    alphas = []
    for c in range(2):
        l, s, n = length_scale[c], signal_std[c], noise_std[c]
        d2 = ((X[:, None, :] - X[None, :, :]) ** 2).sum(-1)
        K = s * s * np.exp(-d2 / (2 * l * l)) + n * n * np.eye(len(X))
        alphas.append(np.linalg.solve(K, currents[:, c] - mean[c]))

    def field(p, t):
        d2 = ((X - np.asarray(p)[None, :]) ** 2).sum(-1)
        return np.array([mean[c] + (signal_std[c] ** 2 * np.exp(-d2 / (2 * length_scale[c] ** 2))) @ alphas[c]
                         for c in range(2)])
    return field


def local_field(flow, p0, t0: float, h: float = 0.5):
    """The true current at ``p0`` and its central-difference gradient (h m), at ``t0``: a linear field."""
    c0 = _current(flow, p0, t0)
    gx = (_current(flow, p0 + [h, 0.0], t0) - _current(flow, p0 - [h, 0.0], t0)) / (2 * h)
    gy = (_current(flow, p0 + [0.0, h], t0) - _current(flow, p0 - [0.0, h], t0)) / (2 * h)
    if not (np.all(np.isfinite(gx)) and np.all(np.isfinite(gy))):
        gx = gy = np.zeros(2)
    G = np.stack([gx, gy], axis=1)            # G[:, j] = d current / d coordinate j
    return lambda p, t: c0 + G @ (np.asarray(p) - p0)


def windows_of(flow, episodes, leads, weave=(0.0, 60.0)):
    """(episode, lead, positions, currents, t end, goal) for each episode and lead whose track holds."""
    for ep, (start, goal, t0) in episodes:
        for lead in leads:
            track = sail(flow, start, goal, t0, lead, weave=weave)
            if track is None or len(track[0]) < WINDOW:
                continue
            ps, cs, t_end = track
            yield ep, lead, ps[-WINDOW:], cs[-WINDOW:], t_end, np.asarray(goal, dtype=float)


def score_case(flow, episodes, leads, gpr, weave=(0.0, 60.0)) -> list[dict]:
    """One record per window: the true drift's endpoints and each predictor's."""
    rows = []
    truth = lambda p, t: _current(flow, p, t)
    for ep, lead, ps, cs, t_end, goal in windows_of(flow, episodes, leads, weave):
        p0 = ps[-1]
        fields = {"persist": (lambda c: (lambda p, t: c))(cs[-1].copy()),
                  "window": window_field(ps, cs, *gpr),
                  "fit": fit_field(ps, cs),
                  "local": local_field(flow, p0, t_end),
                  "frozen": (lambda te: (lambda p, t: _current(flow, p, te)))(t_end)}
        true_end = drift(truth, p0, t_end, bounds=flow.bounds)
        rows.append({"episode": ep, "lead": lead, "p0": p0.tolist(), "goal": goal.tolist(),
                     "truth": true_end.tolist(),
                     **{k: drift(f, p0, t_end, bounds=flow.bounds).tolist() for k, f in fields.items()}})
    return rows


def summarise(rows) -> dict:
    """Per horizon: n, the median true drift length, and per predictor the median relative endpoint error and
    the decision score (fraction of decisive windows whose predicted made-good has the true one's sign)."""
    out = {}
    for h_i, h in enumerate(HORIZONS):
        p0 = np.array([r["p0"] for r in rows])
        goal = np.array([r["goal"] for r in rows])
        true = np.array([r["truth"][h_i] for r in rows])
        length = np.maximum(np.hypot(*(true - p0).T), 1.0)
        d0 = np.hypot(*(goal - p0).T)
        made_true = d0 - np.hypot(*(goal - true).T)
        decisive = np.abs(made_true) > DECISIVE
        entry = {"n": len(rows), "drift_m": float(np.median(length)), "decisive": int(decisive.sum()),
                 "true_gain": float(np.mean(made_true > DECISIVE))}
        for k in PREDICTORS:
            pred = np.array([r[k][h_i] for r in rows])
            err = np.hypot(*(pred - true).T) / length
            made = d0 - np.hypot(*(goal - pred).T)
            right = np.sign(made[decisive]) == np.sign(made_true[decisive])
            says = made > DECISIVE       # the windows where this predictor would let the current carry the boat
            entry[k] = {"error": float(np.median(err)),
                        "decision": float(right.mean()) if decisive.any() else float("nan"),
                        "says": int(says.sum()),
                        "precision": float((made_true[says] > 0).mean()) if says.any() else float("nan")}
        out[f"{h:g}"] = entry
    return out


def markdown(summaries: dict) -> str:
    head = ("| case | H (s) | windows | drift (m) | made good > 10 m | "
            + " | ".join(f"{k}: error / sign / says (right)" for k in PREDICTORS) + " |")
    lines = [head, "|" + "---|" * (5 + len(PREDICTORS))]
    for case, by_h in summaries.items():
        for h, e in by_h.items():
            cells = " | ".join(f"{e[k]['error']:.2f} / {e[k]['decision']:.2f} / {e[k]['says']} "
                               f"({e[k]['precision']:.2f})" for k in PREDICTORS)
            lines.append(f"| {case} | {h} | {e['n']} | {e['drift_m']:.0f} | {e['true_gain']:.2f} | {cells} |")
    return "\n".join(lines)


def point_change(flow, rng, points: int = 200, lags=HORIZONS) -> dict:
    """How fast the current at a fixed point changes: over ``points`` random water points and start times
    (``rng``), the median of |c(t + lag) - c(t)| / |c(t)| per lag (s), and the median speed |c(t)|."""
    from khalasi_flow_sim.field import phase_period

    x0, x1, y0, y1 = flow.bounds
    period = phase_period(flow)
    xs, ys, ts = [], [], []
    while len(xs) < points:
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        t = float(rng.uniform(0.0, period)) if period > 0 else 0.0
        if np.all(np.isfinite(_current(flow, (x, y), t))):
            xs.append(x), ys.append(y), ts.append(t)
    c0 = np.array([_current(flow, (x, y), t) for x, y, t in zip(xs, ys, ts)])
    speed = np.maximum(np.hypot(*c0.T), 1e-6)
    out = {"speed": float(np.median(speed))}
    for lag in lags:
        c1 = np.array([_current(flow, (x, y), t + lag) for x, y, t in zip(xs, ys, ts)])
        ok = np.all(np.isfinite(c1), axis=1)
        out[f"{lag:g}"] = float(np.median(np.hypot(*(c1 - c0)[ok].T) / speed[ok]))
    return out


def family_episodes(seed: int, count: int, rng_seed: int, variant: str = ""):
    """``count`` (start, goal, t0) on the random layout of ``family:SEED[:variant]`` (seeded), as the env draws
    them."""
    from khalasi_policy.layouts import make_layout

    from khalasi_flow_sim import make_flow
    from khalasi_flow_sim.field import phase_period

    flow = make_flow(f"family:{seed}" + (f":{variant}" if variant else ""))
    layout = make_layout("random")
    rng = np.random.default_rng(rng_seed)
    eps = []
    for i in range(count):
        t0 = float(rng.uniform(0.0, phase_period(flow)))
        start, goal, valid = layout.sample(flow, rng, index=i, t=t0)
        if valid:
            eps.append((i, (np.asarray(start), np.asarray(goal), t0)))
    return flow, eps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--store", type=Path, default=Path("results/generalisation_n100/chunks.jsonl"))
    ap.add_argument("--reference", default="astar_los", help="the store's records whose starts and goals are used")
    ap.add_argument("--case", action="append", default=None, help=f"a benchmark case (default {DEFAULT_CASES})")
    ap.add_argument("--episodes", type=int, default=30, help="the first N episodes of each case (default 30)")
    ap.add_argument("--lead", type=float, nargs="+", default=[27.5, 100.0],
                    help="seconds sailed before the window ends (default 27.5 100)")
    ap.add_argument("--family-first", type=int, default=None, help="also family worlds from this seed on")
    ap.add_argument("--family-count", type=int, default=10)
    ap.add_argument("--family-episodes", type=int, default=6)
    ap.add_argument("--cells", action="store_true", help="the family's cells worlds (family:SEED:cells, every "
                                                          "seed) instead of its moderate plain ones")
    ap.add_argument("--weave", type=float, nargs=2, default=[0.0, 60.0], metavar=("AMPLITUDE", "WAVELENGTH"),
                    help="sail a sinusoid of this amplitude and wavelength (m) about the line (default 0 60: "
                         "straight)")
    ap.add_argument("--seed", type=int, default=0, help="the fixed points' draw (default 0)")
    ap.add_argument("--json", type=Path, default=None, help="write every window's record here")
    args = ap.parse_args(argv)
    if args.episodes < 1 or any(not x >= WINDOW * DT for x in args.lead):
        ap.error(f"--episodes must be >= 1 and every --lead at least {WINDOW * DT:g} s (a full window)")
    if not (args.weave[0] >= 0 and args.weave[1] > 0):
        ap.error("--weave needs an amplitude >= 0 and a wavelength > 0 (m)")
    weave = tuple(args.weave)
    from khalasi_gpr.reconstructor import DEFAULT_LENGTH_SCALE, DEFAULT_NOISE_STD, DEFAULT_SIGNAL_STD
    from khalasi_policy.generalisation import build_flow

    gpr = (DEFAULT_LENGTH_SCALE, DEFAULT_SIGNAL_STD, DEFAULT_NOISE_STD)
    cases = cli_cases(args.case or list(DEFAULT_CASES), "drift_predictability")
    if cases is None:
        return 2
    if not args.store.exists():
        print(f"drift_predictability: no chunk store at {args.store}", file=sys.stderr)
        return 2
    summaries, records, changes = {}, {}, {}
    for case in cases:
        ref = stored_records(args.store, case.name).get(args.reference, {})
        eps = [(i, (ref[i]["start"], ref[i]["goal"], float(ref[i]["t0"]))) for i in sorted(ref)[:args.episodes]]
        if not eps:
            print(f"skipped {case.name}: no {args.reference} records in {args.store}", file=sys.stderr)
            continue
        flow = build_flow(case)
        rows = score_case(flow, eps, args.lead, gpr, weave)
        records[case.name], summaries[case.name] = rows, summarise(rows)
        changes[case.name] = point_change(flow, np.random.default_rng(args.seed))
        print(f"{case.name}: {len(rows)} windows", file=sys.stderr)
    if args.family_first is not None:
        seeds = (range(args.family_first, args.family_first + args.family_count) if args.cells else
                 [int(w.split(":")[1]) for w in peak_worlds(args.family_count, args.family_first, 0.45, 0.80)])
        rows, fam_changes = [], []
        for seed in seeds:
            flow, eps = family_episodes(seed, args.family_episodes, rng_seed=seed,
                                        variant="cells" if args.cells else "")
            rows += [dict(r, world=seed) for r in score_case(flow, eps, args.lead, gpr, weave)]
            fam_changes.append(point_change(flow, np.random.default_rng(args.seed), points=40))
        used = len(seeds)
        name = (f"family:{args.family_first}+:cells ({used} worlds)" if args.cells
                else f"family:{args.family_first}+ (peak 0.45-0.80, {used} worlds)")
        records[name], summaries[name] = rows, summarise(rows)
        changes[name] = {k: float(np.median([c[k] for c in fam_changes])) for k in fam_changes[0]}
        print(f"{name}: {len(rows)} windows", file=sys.stderr)
    if not summaries:
        print("drift_predictability: no case had windows", file=sys.stderr)
        return 2
    track = ("the straight start-goal line" if not weave[0] > 0 else
             f"a {weave[0]:g} m / {weave[1]:g} m weave about the start-goal line "
             f"({weave_path_factor(*weave):.3f} m sailed per m made good)")
    print(f"Drift prediction from a window on {track} (leads {args.lead} s, {WINDOW} samples "
          f"at {DT:g} s): median endpoint error / true drift length, and the fraction of windows whose true drift "
          f"makes good or loses more than {DECISIVE:g} m where the predictor gets the sign right, and how many "
          f"windows it says a drift makes good more than {DECISIVE:g} m "
          "(the fraction of them where it truly makes good)\n")
    print(markdown(summaries))
    print(f"\nHow fast the current at a fixed point changes ({args.seed=}: 200 random water points and start times "
          "per flow, 40 per family world and the worlds' median): the median |c(t + lag) - c(t)| / |c(t)|\n")
    print("| case | median speed (m/s) | " + " | ".join(f"lag {h:g} s" for h in HORIZONS) + " |")
    print("|" + "---|" * (2 + len(HORIZONS)))
    for name, c in changes.items():
        print(f"| {name} | {c['speed']:.2f} | " + " | ".join(f"{c[f'{h:g}']:.2f}" for h in HORIZONS) + " |")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"summary": summaries, "point_change": changes,
                                          "windows": records}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
