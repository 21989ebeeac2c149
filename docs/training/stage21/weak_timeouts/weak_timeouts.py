"""Stage 21's screen: why the shipped policy timed out on 15 of 25 episodes of wake:1000029 (inflow 0.147 m/s).

    python docs/training/stage21/weak_timeouts/weak_timeouts.py

Flies the screen's episode 0 there (vertical layout, seed 2500) with the shipped policy and with stage 21's
candidate (the same plus the pace on the chart route's remaining length); prints, along the shipped policy's track,
the steer point's distance (what stage 20's pace reads), the route still to cross (what stage 21's reads) and the
straight distance to the goal; draws both tracks over the flow at the episode's start (episode_0.png).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from khalasi_flow_sim import Chart, make_flow
from khalasi_flow_sim.field import velocity_on_grid
from khalasi_policy.evaluate import make_controller
from khalasi_policy.evaluation import evaluate_controller
from khalasi_policy.planning import ChartRoute

HERE = Path(__file__).resolve().parent
FLOW, SEED, EPISODE = "wake:1000029", 2500, 0
POLICIES = {"shipped (stage 20)": "khalasi",
            "stage 21 candidate": "docs/training/stage21/khalasi_pace0.9_pcl8_route.pt"}


def main() -> None:
    flow = make_flow(FLOW)
    runs = {}
    for label, spec in POLICIES.items():
        ctl, cfg = make_controller(spec)
        r = evaluate_controller(ctl, flow, "vertical", 1, seed=SEED, config=cfg, first_episode=EPISODE,
                                trajectories=True)[0]
        runs[label] = (r, cfg)
        end = np.round(r["trajectory"][-1][:2], 1)
        print(f"{label}: {r['status']} after {r['steps']} steps, {r['thrust_impulse']:.0f} N s, "
              f"start {np.round(r['start'], 1)}, goal {np.round(r['goal'], 1)}, end {end}")
    r, cfg = runs["shipped (stage 20)"]
    ocfg = cfg.observation
    route = ChartRoute(Chart.of_flow(flow, cfg.chart_resolution), ocfg.route_clearance, ocfg.route_cell)
    tr, goal = np.array(r["trajectory"]), r["goal"]
    print("along the shipped policy's track: step, steer point's distance / route still to cross / straight (m)")
    for k in range(0, len(tr), 125):
        wx, wy, left = route.plan(tr[k, 0], tr[k, 1], goal[0], goal[1], ocfg.route_lookahead)
        print(f"  {k:5d}: {np.hypot(wx - tr[k, 0], wy - tr[k, 1]):6.1f} / {left:6.1f} / "
              f"{np.hypot(goal[0] - tr[k, 0], goal[1] - tr[k, 1]):6.1f}")
    x0, x1, y0, y1 = flow.bounds
    xs, ys = np.linspace(x0, x1, 150), np.linspace(y0, y1, 75)
    u, v = velocity_on_grid(flow, xs, ys, r["t0"])
    fig, ax = plt.subplots(figsize=(11, 5))
    im = ax.pcolormesh(xs, ys, np.hypot(u, v), shading="auto", cmap="Blues", vmin=0, vmax=0.3)
    ax.streamplot(xs, ys, np.nan_to_num(u), np.nan_to_num(v), color="0.6", density=1.2, linewidth=0.5)
    for (label, (rec, _)), col in zip(runs.items(), "rg"):
        t = np.array(rec["trajectory"])
        ax.plot(t[:, 0], t[:, 1], col, lw=1.2, label=f"{label}: {rec['status']} ({len(t) - 1} steps, "
                                                     f"{rec['thrust_impulse']:.0f} N s)")
    ax.plot(*r["start"], "ko")
    ax.plot(*goal, "k*", ms=12)
    ax.set_title(f"{FLOW} (inflow 0.147 m/s), vertical layout, seed {SEED} episode {EPISODE}; "
                 "flow at its start, blank = land", fontsize=10)
    ax.set_aspect("equal")
    ax.legend(fontsize=8, loc="lower right")
    fig.colorbar(im, ax=ax, label="current (m/s)")
    fig.savefig(HERE / "episode_0.png", dpi=90, bbox_inches="tight")


if __name__ == "__main__":
    main()
