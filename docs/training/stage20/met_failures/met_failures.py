"""Stage 20's two new MET failures on the 100-episode benchmark, flown again beside stage 19's policy.

    python docs/training/stage20/met_failures/met_failures.py

Episodes 3 and 30 of met_arctic20km_2017-02/random (seed 1700): stage 19 reached both, stage 20 (the pace) timed out
on 3 and collided on 30.  Prints each run's outcome and, along stage 20's track, the current at the boat and its
component toward the goal; draws both tracks over the flow at the episode's start (met_episodes_3_30.png).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from khalasi_flow_sim.field import velocity_on_grid
from khalasi_policy import generalisation as g
from khalasi_policy.evaluate import make_controller
from khalasi_policy.evaluation import evaluate_controller

HERE = Path(__file__).resolve().parent
POLICIES = {"stage 20 (khalasi)": "khalasi", "stage 19": "docs/training/stage19/fh630k_on12_of.pt"}
EPISODES = (3, 30)


def main() -> None:
    case = next(c for c in g.benchmark_cases()[0] if c.name.startswith("met_arctic"))
    flow = g.build_flow(case)
    runs = {}
    for label, spec in POLICIES.items():
        ctl, cfg = make_controller(spec)
        for ep in EPISODES:
            r = evaluate_controller(ctl, flow, case.layout, 1, seed=case.seed, config=cfg, first_episode=ep,
                                    trajectories=True)[0]
            runs[label, ep] = r
            end = np.round(r["trajectory"][-1][:2], 1)
            print(f"{label}, episode {ep}: {r['status']} after {r['steps']} steps, {r['thrust_impulse']:.0f} N s, "
                  f"start {np.round(r['start'], 1)}, goal {np.round(r['goal'], 1)}, end {end}")
    x0, x1, y0, y1 = flow.bounds
    xs, ys = np.linspace(x0, x1, 120), np.linspace(y0, y1, 120)
    fig, axs = plt.subplots(1, 2, figsize=(13, 6))
    for ax, ep in zip(axs, EPISODES):
        r20 = runs["stage 20 (khalasi)", ep]
        u, v = velocity_on_grid(flow, xs, ys, r20["t0"])
        im = ax.pcolormesh(xs, ys, np.hypot(u, v), shading="auto", cmap="Blues", vmin=0, vmax=0.8)
        ax.streamplot(xs, ys, np.nan_to_num(u), np.nan_to_num(v), color="0.6", density=1.2, linewidth=0.5)
        for (label, e), col in zip([(k, ep) for k in POLICIES], "rg"):
            tr = np.array(runs[label, e]["trajectory"])
            ax.plot(tr[:, 0], tr[:, 1], col, lw=1.2, label=f"{label}: {runs[label, e]['status']} ({len(tr) - 1} steps)")
        ax.plot(*r20["start"], "ko")
        ax.plot(*r20["goal"], "k*", ms=12)
        ax.set_title(f"MET benchmark episode {ep} (flow at its start; blank = land)", fontsize=10)
        ax.set_aspect("equal")
        ax.legend(fontsize=8)
        # the current at the boat along stage 20's track, and its component toward the goal
        tr = np.array(r20["trajectory"])
        t = r20["t0"] + 0.5 * np.arange(len(tr))
        cu, cv = flow.velocity(tr[:, 0], tr[:, 1], t)
        gx, gy = (np.asarray(r20["goal"])[None, :] - tr[:, :2]).T
        along = (cu * gx + cv * gy) / np.maximum(np.hypot(gx, gy), 1e-6)
        for k in range(0, len(tr), max(1, len(tr) // 12)):
            print(f"  episode {ep} step {k}: at {np.round(tr[k, :2], 1)}, current {np.hypot(cu[k], cv[k]):.2f} m/s "
                  f"({along[k]:+.2f} toward the goal), thrust {np.round(tr[k, 2:], 2)} N")
    fig.colorbar(im, ax=axs, label="current (m/s)")
    fig.savefig(HERE / "met_episodes_3_30.png", dpi=90)


if __name__ == "__main__":
    main()
