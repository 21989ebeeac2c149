"""Why a policy fails off its training distribution: uniform currents, vertical layout (issue 17's diagnosis).

    python scripts/diagnose_policy.py [--policy khalasi] [--episodes 20] [--seed 7]

Flies the policy and go-to-goal at its prior's duty (0.35) in still water and in uniform currents
along (east), against (west) and across (north) the crossing, and prints success, statuses, the mean
impulse of reached episodes and, for failed ones, the final distance to the goal, the mean thrust
over their last 200 steps and the mean heading error (angle between the bow and the bearing to the
goal) over the episode.  A policy that learned the wakes' eastward drift as a constant steers off
the bearing in still water; one that expects a helpful current idles where none comes.
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

from khalasi_policy.controllers import GoToGoalController
from khalasi_policy.evaluation import evaluate_controller
from khalasi_policy.policy import load_policy


class Uniform:
    """A uniform current over the paper's 300 m x 100 m domain."""

    def __init__(self, u: float, v: float):
        self.u, self.v = float(u), float(v)
        self.bounds = (0.0, 300.0, 0.0, 100.0)
        self.peak_speed = max(float(np.hypot(u, v)), 1e-6)

    def velocity(self, x, y, t):
        x = np.asarray(x, dtype=float)
        return np.full(x.shape, self.u), np.full(x.shape, self.v)


CASES = {"still": (0.0, 0.0), "east 0.25": (0.25, 0.0), "east 0.5": (0.5, 0.0), "west 0.25": (-0.25, 0.0),
         "north 0.3": (0.0, 0.3), "north 0.5": (0.0, 0.5)}


def heading_error(rec) -> float:
    tr = np.asarray(rec["trajectory"])
    d = np.diff(tr[:, :2], axis=0)
    course = np.arctan2(d[:, 1], d[:, 0])
    bearing = np.arctan2(rec["goal"][1] - tr[:-1, 1], rec["goal"][0] - tr[:-1, 0])
    return float(np.degrees(np.mean(np.abs((course - bearing + np.pi) % (2 * np.pi) - np.pi))))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append", default=None, help="policy name or file (repeatable)")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    print("| case | controller | success | statuses | impulse (reached, N s) | failed: final distance (m) "
          "| failed: thrust last 200 steps (N) | course - bearing (deg) |")
    print("|---|---|---:|---|---:|---:|---:|---:|")
    for name, (u, v) in CASES.items():
        flow = Uniform(u, v)
        for spec in args.policy or ["khalasi"]:
            pol = load_policy(spec)
            for label, ctrl in ((pol.name, pol), ("go_to_goal 0.35", GoToGoalController(0.35))):
                if label.startswith("go_to_goal") and spec != (args.policy or ["khalasi"])[0]:
                    continue
                recs = evaluate_controller(ctrl, flow, "vertical", args.episodes, args.seed, pol.env_config,
                                           trajectories=True)
                ok = [r for r in recs if r["success"]]
                bad = [r for r in recs if not r["success"]]
                st = {}
                for r in recs:
                    st[r["status"]] = st.get(r["status"], 0) + 1
                imp = np.mean([r["thrust_impulse"] for r in ok]) if ok else float("nan")
                fd = np.mean([np.hypot(r["trajectory"][-1][0] - r["goal"][0], r["trajectory"][-1][1] - r["goal"][1])
                              for r in bad]) if bad else float("nan")
                th = np.mean([np.mean([abs(p[2]) + abs(p[3]) for p in r["trajectory"][-200:]]) for r in bad]) \
                    if bad else float("nan")
                he = np.mean([heading_error(r) for r in recs])
                print(f"| {name} | {label} | {len(ok) / len(recs):.2f} | {st} | {imp:.0f} | {fd:.0f} | {th:.2f} "
                      f"| {he:.0f} |", flush=True)


if __name__ == "__main__":
    main()
