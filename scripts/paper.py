"""Reproduce the paper's tables and figures on our code: ``make paper`` (or ``make paper-quick``).

    .venv/bin/python scripts/paper.py [--quick] [--out results] [--workers 2] [--no-oracle]
                                      [--khalasi khalasi] [--naive naive] [--allow-standin]

Writes ``<out>/paper.md`` (every table, the figures, timings and provenance),
``<out>/paper_records.json`` (every episode record, without trajectories)
and the PNGs:

* **Table I**: Khalasi's success per cylinder flow (oscillating, single,
  double) x spawn layout (vertical, L-shaped, 10 x 10 grid).
* **Table II**: thrust impulse (N s, mean +- std over successful episodes, the
  first ``energy`` vertical-layout episodes of each flow, the same episodes for
  every controller) for Khalasi, A* and naive RL, the oracle's lower bound and
  its rollout, and the efficiencies computed the paper's way:
  ``(baseline - khalasi) / baseline`` per baseline and their mean.
* **Oracle convergence**: the refinement table of the first vertical episode of
  each flow (``converge_oracle``), its cost reported separately.
* **Fig. 5** ``fig5_trajectories.png``: sample trajectories over the flow speed
  at the episode's start, coloured by the thrust impulse of each step.
* **Fig. 6** ``fig6_grid.png``: 10 x 10 spawn grid, target (290, 50), 5 flow
  initialisations per point: success rate and mean energy per point.
* **Generalisation** ``fig7_generalisation.png``: double gyre, quad gyre and the
  real-ocean samples in ``../shared/data/ocean`` (``$KHALASI_OCEAN_DATA``;
  rescaled to 300 m / 0.8 m/s peak, 2x refined as the paper), random layout
  (start and goal >= 50 m apart): success and sample trajectories (green
  reached, red failed).  A missing file or a flow that fails to load is skipped
  with its reason in the markdown.

``--oracle-only`` runs just the oracle's part into ``<out>/oracle.md`` (and
``oracle_records.json``), next to the controllers' energies on the same
episodes read from an existing ``<out>/paper_records.json`` (e.g. after a
``--no-oracle`` run); ``--reuse-oracle`` re-renders it from a saved
``oracle_records.json`` of the same scale and seed (the oracle does not depend
on the controllers).  ``--quick`` runs a few episodes of everything (a CI smoke test of the
pipeline, minutes); the full scale targets <= 30 min on the 2-core machine
without the oracle (``--no-oracle``).  Policies: ``--khalasi``/``--naive``
take a shipped name or a policy path; ``--allow-standin`` substitutes the
go-to-goal controller for a policy that cannot be loaded (labelled as such
everywhere), for pipeline tests before policies ship.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CYLINDERS = ("oscillating_cylinder", "single_cylinder", "double_cylinder")   # the paper's column order
LAYOUTS = ("vertical", "l_shaped", "grid")
PRETTY = {"oscillating_cylinder": "Oscillating single cylinder", "single_cylinder": "Static single cylinder",
          "double_cylinder": "Static double cylinder", "double_gyre": "Double gyre", "quad_gyre": "Quad gyre",
          "vertical": "Vertical spawn", "l_shaped": "L-shaped spawn", "grid": "Grid spawn (10x10)",
          "random": "Random spawn"}
OCEAN_FILES = ("met_arctic20km_2017-02.nc", "noaa_rtofs_washington_2024-10.nc")
PAPER_TABLE1 = {"oscillating_cylinder": (95, 80, 94.33), "single_cylinder": (100, 90, 92.98),
                "double_cylinder": (70, 95, 95.3)}
PAPER_TABLE2 = {"oscillating_cylinder": ((111.38, 28.48), (164.79, 8.54), (183.68, 25.42), 35.89),
                "single_cylinder": ((80.97, 18.93), (161.30, 9.23), (174.26, 17.31), 51.67),
                "double_cylinder": ((98.40, 21.93), (166.47, 8.65), (179.72, 24.23), 43.07)}

SCALES = {
    # episodes per job; grid = 100 points x 5 flow initialisations at full scale
    "full": {"vertical": 100, "l_shaped": 100, "grid": 500, "energy": 50, "general": 100, "traj": 3,
             "traj_general": 8, "oracle": 3, "chunk": 10, "converge_seconds": 900.0, "converge_levels": 7},
    # what one session's leftover CPU affords: 20 episodes per table cell, the grid's
    # 100 points once, the same seeds and code as full (results/ says which scale made it)
    "medium": {"vertical": 20, "l_shaped": 20, "grid": 100, "energy": 20, "general": 20, "traj": 3,
               "traj_general": 4, "oracle": 2, "chunk": 10, "converge_seconds": 60.0, "converge_levels": 5},
    "quick": {"vertical": 2, "l_shaped": 2, "grid": 10, "energy": 2, "general": 2, "traj": 1,
              "traj_general": 2, "oracle": 1, "chunk": 5, "converge_seconds": 5.0, "converge_levels": 3},
}


def ocean_dir() -> Path:
    return Path(os.environ.get("KHALASI_OCEAN_DATA", REPO.parent / "shared" / "data" / "ocean"))


def resolve_policy(role: str, spec: str, allow_standin: bool):
    """(controller spec for the jobs, label for the tables, note)."""
    from khalasi_policy.policy import PolicyLoadError, load_policy

    try:
        pol = load_policy(spec)
        return spec, role, f"{role}: `{pol.path.relative_to(REPO) if pol.path.is_relative_to(REPO) else pol.path}`"
    except PolicyLoadError as e:
        if not allow_standin:
            raise SystemExit(f"paper.py: cannot load the {role} policy ({e}); pass --{role} PATH "
                             f"or --allow-standin for a pipeline test")
        return "go_to_goal", f"{role} (stand-in: go_to_goal)", \
            f"{role}: **stand-in go-to-goal controller** (policy not loadable: {e})"


def general_flows(skipped: list):
    """Generalisation flow specs that load, appending (spec, reason) of the others to ``skipped``."""
    from khalasi_policy.evaluate import load_flow

    specs = ["double_gyre", "quad_gyre"]
    d = ocean_dir()
    for name in OCEAN_FILES:
        p = d / name
        if p.exists():
            specs.append(str(p))
        else:
            skipped.append((name, f"not found in {d}"))
    ok = []
    for s in specs:
        try:
            load_flow(s)
            ok.append(s)
        except Exception as e:  # noqa: BLE001 - any loader failure is reported, not fatal
            skipped.append((Path(s).name, f"{type(e).__name__}: {e}"))
    return ok


# ---- statistics --------------------------------------------------------------------------
def select(records, controller, flow, layout, n=None):
    rs = [r for r in records if r["controller"] == controller and r["flow"] == flow and r["layout"] == layout]
    rs.sort(key=lambda r: r["episode_index"])
    return rs[:n] if n is not None else rs


def success_rate(rs):
    return float(np.mean([r["success"] for r in rs])) if rs else float("nan")


def energy_stats(rs, key="thrust_impulse"):
    e = [r[key] for r in rs if r["success"]]
    return (float(np.mean(e)), float(np.std(e)), len(e)) if e else (float("nan"), float("nan"), 0)


def pm(mean, std, digits=1):
    return "n/a" if not np.isfinite(mean) else f"{mean:.{digits}f} ± {std:.{digits}f}"


def pct(x):
    return "n/a" if not np.isfinite(x) else f"{100 * x:.1f} %"


def efficiency(baseline, ours):
    return (baseline - ours) / baseline if np.isfinite(baseline) and np.isfinite(ours) and baseline > 0 else float("nan")


# ---- figures ----------------------------------------------------------------------------------
def _flow_background(ax, flow, t, n=240):
    x0, x1, y0, y1 = flow.bounds
    ny = max(int(n * (y1 - y0) / (x1 - x0)), 20)
    xs, ys = np.linspace(x0, x1, n), np.linspace(y0, y1, ny)
    X, Y = np.meshgrid(xs, ys)
    u, v = flow.velocity(X, Y, t)
    speed = np.hypot(u, v)
    im = ax.imshow(speed, origin="lower", extent=(x0, x1, y0, y1), cmap="Blues", alpha=0.85,
                   vmin=0, vmax=np.nanmax(speed) if np.isfinite(speed).any() else 1.0)
    k = max(n // 24, 1)
    ax.quiver(X[::k, ::k], Y[::k, ::k], u[::k, ::k], v[::k, ::k], color="0.35", alpha=0.6, width=0.002)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    return im


def fig_trajectories(path, flows, trajs, title_of, dt=0.5, colour="energy", ncols=1):
    """One panel per flow: trajectories over the flow at their start (energy-coloured or by outcome)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    n = len(flows)
    ncols = min(ncols, n)
    nrows = int(np.ceil(n / ncols))
    w = 10.0 if ncols == 1 else 6.0 * ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(w, (3.9 if ncols == 1 else 5.2) * nrows), squeeze=False,
                             layout="constrained")
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    lc = None
    for ax, (key, flow) in zip(axes.ravel(), flows.items()):
        recs = trajs.get(key, [])
        im = _flow_background(ax, flow, recs[0]["t0"] if recs else 0.0)
        for r in recs:
            tr = np.asarray(r["trajectory"])
            pts = tr[:, :2]
            seg = np.stack([pts[:-1], pts[1:]], 1)
            if colour == "energy":
                e = dt * (np.abs(tr[1:, 2]) + np.abs(tr[1:, 3]))
                lc = LineCollection(seg, array=e, cmap="plasma", linewidths=2.0, norm=plt.Normalize(0, 10.0))
                ax.add_collection(lc)
            else:
                ax.plot(pts[:, 0], pts[:, 1], color="tab:green" if r["success"] else "tab:red", lw=1.6)
            ax.plot(*pts[0], "o", color="k", ms=4)
            ax.add_patch(plt.Circle(r["goal"], 5.0, color="tab:orange", alpha=0.8))
        ax.set_title(title_of(key, recs), fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        fig.colorbar(im, ax=ax, label="flow speed [m/s]", fraction=0.025)
    if colour == "energy" and lc is not None:
        fig.colorbar(lc, ax=axes.ravel().tolist(), label="thrust impulse per step [N s]", fraction=0.02,
                     location="bottom")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def grid_maps(records, flow_key):
    """(success (10,10), energy (10,10), counts) per grid point from grid-layout records."""
    succ = np.full((10, 10), np.nan)
    en = np.full((10, 10), np.nan)
    cnt = np.zeros((10, 10), dtype=int)
    by_point: dict = {}
    for r in records:
        by_point.setdefault(r["episode_index"] % 100, []).append(r)
    for p, rs in by_point.items():
        j, i = divmod(p, 10)
        valid = [r for r in rs if r.get("spawn_valid", True)]
        if not valid:
            continue
        cnt[j, i] = len(valid)
        succ[j, i] = success_rate(valid)
        e = [r["thrust_impulse"] for r in valid if r["success"]]
        en[j, i] = np.mean(e) if e else np.nan
    return succ, en, cnt


def fig_grid(path, maps, bounds):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(maps)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 4.4), squeeze=False, layout="constrained")
    x0, x1, y0, y1 = bounds
    for k, (key, (succ, en, cnt)) in enumerate(maps.items()):
        for row, (data, cmap, label, vmax) in enumerate(((succ, "RdYlGn", "success rate", 1.0),
                                                         (en, "viridis", "thrust impulse [N s]", None))):
            ax = axes[row, k]
            im = ax.imshow(data, origin="lower", extent=(x0, x1, y0, y1), cmap=cmap, vmin=0, vmax=vmax,
                           aspect="equal")
            ax.plot(290, 50, "*", color="tab:red", ms=12)
            ax.set_title(f"{PRETTY.get(key, key)}: {label}", fontsize=9)
            fig.colorbar(im, ax=ax, fraction=0.02)
            if row == 1:
                ax.set_xlabel("spawn x [m]")
            if k == 0:
                ax.set_ylabel("spawn y [m]")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


# ---- the oracle ---------------------------------------------------------------------------------
def rollout_oracle_config(quick: bool):
    """The discretisation of the oracle's rollouts (coarser for --quick)."""
    from khalasi_policy.oracle import OracleConfig
    return OracleConfig() if not quick else OracleConfig(cell=5.0, time_step=5.0)


def run_oracle(flows, cylinders, S, seed: int, quick: bool):
    """Oracle rollouts (first S['oracle'] vertical episodes) and the convergence table of episode 0, per flow."""
    from khalasi_policy.oracle import OracleConfig, OracleController, converge_oracle
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.evaluation import evaluate

    ocfg = rollout_oracle_config(quick)
    # Full scale starts at the env's own time step (0.5 s), so only the cell is refined (5 -> 2.5 ->
    # 1.25 m) and there is no time-step error left to converge.
    start_cfg = OracleConfig(cell=5.0, time_step=0.5) if not quick else OracleConfig(cell=10.0, time_step=5.0)
    horizon = EnvConfig().max_steps * EnvConfig().dt
    oracle, conv = {}, {}
    for f in cylinders:
        ctl = OracleController(ocfg)
        t = time.perf_counter()
        recs = evaluate(ctl, flows[f], "vertical", S["oracle"], seed=seed)
        for r, v, sec in zip(recs, ctl.values, ctl.solve_seconds):
            r.update(oracle_value=float(v), oracle_solve_s=float(sec), controller="oracle", flow=f, layout="vertical")
        print(f"oracle {f}: {len(recs)} episodes in {time.perf_counter() - t:.0f} s", file=sys.stderr, flush=True)
        oracle[f] = recs
        r0 = recs[0]
        conv[f], _ = converge_oracle(flows[f], r0["start"], r0["goal"], r0["t0"], horizon, start_cfg,
                                     max_seconds=S["converge_seconds"], max_levels=S["converge_levels"],
                                     progress=True)
    return oracle, conv, ocfg


def oracle_rows(oracle, records, k_spec, cylinders):
    """Table II rows: the oracle's bound, its rollout and Khalasi's ratio to the bound."""
    return [
        "| oracle lower bound (DP value at the rollout cell, a coarse estimate: see the convergence tables) | "
        + " | ".join(
            f"{pm(np.mean([r['oracle_value'] for r in oracle[f]]), np.std([r['oracle_value'] for r in oracle[f]]))}"
            f" (n={len(oracle[f])})" for f in cylinders) + " |",
        "| oracle policy rolled out in the env | " + " | ".join(
            f"{pm(*energy_stats(oracle[f])[:2])} ({sum(r['success'] for r in oracle[f])}/{len(oracle[f])} reached)"
            for f in cylinders) + " |",
        "| Khalasi / oracle bound, same episodes | " + " | ".join(
            _ratio(select(records, k_spec, f, "vertical"), oracle[f]) for f in cylinders) + " |"]


def converged_bounds(oracle, conv, others, records, specs, cylinders) -> list[str]:
    """Episode 0's lower bound from the finest converged table, beside what each controller spent there.

    The rollout rows above use the coarse rollout cell; this is the bound the convergence tables support.
    A flow with no converged table says so and shows its finest value, which is then not a proven bound."""
    tables = _all_tables(conv, others)
    md = ["## Converged lower bound on episode 0 (N s)", "",
          "The finest level of a converged table (any scheme) per flow, next to every controller's thrust "
          "impulse on the same episode and its ratio to the bound (`-`: the controller did not reach the goal).", "",
          "| | " + " | ".join(PRETTY[f] for f in cylinders) + " |", "|---|" + "---:|" * len(cylinders)]
    bound, cells = {}, []
    for f in cylinders:
        last = {lab: t[f][-1] for lab, t in tables.items() if t.get(f)}      # each table's finest level
        done = {lab: r for lab, r in last.items() if r.get("converged")}
        if done:
            lab, r = min(done.items(), key=lambda kv: float(kv[1]["cell_m"]))
            bound[f] = float(r["value_Ns"])
            cells.append(f"**{bound[f]:.1f}** ({lab.replace('_', ' ')}, {r['cell_m']:g} m, "
                         f"change {_change(r['change'])})")
        else:
            r = min(last.values(), key=lambda r: float(r["cell_m"]), default=None)
            cells.append("not converged" + (f" (finest {r['value_Ns']:.1f} at {r['cell_m']:g} m)" if r else ""))
    md.append("| converged lower bound | " + " | ".join(cells) + " |")

    def ep0(rs):
        return next((r for r in rs if r["episode_index"] == 0), None)

    rows = [(spec, {f: ep0(select(records, spec, f, "vertical")) for f in cylinders}) for spec in specs]
    rows.append(("oracle policy rolled out", {f: ep0(oracle.get(f, [])) for f in cylinders}))
    for name, by_flow in rows:
        out = []
        for f in cylinders:
            r = by_flow[f]
            if r is None or not r["success"]:
                out.append("-" if r is not None else "n/a")
            else:
                e = float(r["thrust_impulse"])
                ratio = f" ({e / bound[f]:.1f} x)" if f in bound and bound[f] > 0 else ""
                # A reached episode under a converged bound would mean a bug in the DP or the bookkeeping.
                flag = " **below the bound**" if f in bound and e < bound[f] else ""
                out.append(f"{e:.1f}{ratio}{flag}")
        md.append(f"| {name} | " + " | ".join(out) + " |")
    return md + [""]


def _convergence_table(rows) -> list[str]:
    md = ["| level | refined | cell (m) | step (s) | headings | value (N s) | change | solve (s) |",
          "|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        md.append(f"| {r['level']} | {r['refined']} | {r['cell_m']:g} | {r['time_step_s']:g} | "
                  f"{r['headings']} | {r['value_Ns']:.1f} | {_change(r['change'])} | {r['seconds']:.1f} |")
    return md


def _limits(rows, S) -> str:
    """What a table's refinement ran under: make paper's cap, and scripts/converge_oracle.py's where it went on."""
    caps = sorted({float(r["cap_s"]) for r in rows if "cap_s" in r})
    past = [r for r in rows if float(r.get("tol", 0.02)) < 0.02]
    script = "`scripts/converge_oracle.py` (cap " + " / ".join(f"{c:.0f}" for c in caps) + " s)"
    if caps and all("cap_s" in r for r in rows):
        text = "every level by " + script
    else:
        text = f"levels capped at {S['converge_seconds']:.0f} s" + (", refined further by " + script if caps else "")
    if past:
        text += (", level " + ", ".join(str(r["level"]) for r in past) + " solved past the 2 % rule (tolerance "
                 + " / ".join(sorted({f"{100 * float(r['tol']):g} %" for r in past})) + ") to check it")
    return text


def _all_tables(conv, others) -> dict:
    """The records' own convergence tables (bicubic, direct) and the cross-check schemes', by label."""
    return {"bicubic": conv, **(others or {})}


def _side_by_side(conv, others, cylinders) -> list[str]:
    """Every table's value per cell, one column per scheme: where the schemes agree, and how far each went."""
    tables = _all_tables(conv, others)
    labels = list(tables)
    md = ["Values side by side (N s, per cell; `-`: not solved):", "",
          "| flow | cell (m) | " + " | ".join(lab.replace("_", " ") for lab in labels) + " |",
          "|---|---:|" + "---:|" * len(labels)]
    for f in cylinders:
        by = {lab: {float(r["cell_m"]): r["value_Ns"] for r in tables[lab].get(f, [])} for lab in labels}
        for c in sorted({c for d in by.values() for c in d}, reverse=True):
            md.append(f"| {PRETTY[f]} | {c:g} | " + " | ".join(
                f"{by[lab][c]:.1f}" if c in by[lab] else "-" for lab in labels) + " |")
    return md + [""]


def convergence_section(oracle, conv, ocfg, cylinders, S, others=None):
    md = ["## Energy oracle: convergence of the lower bound", "",
          "Semi-Lagrangian dynamic programme on a time-expanded grid (`khalasi_policy.oracle.solve_oracle`): "
          "the value is the minimum thrust impulse of the relaxed problem (kinematic vessel, free turning, "
          "|u| <= 1.2 m/s, full knowledge of the future flow), a lower bound on any controller's impulse in "
          "the same episode once converged. V is read between nodes by Catmull-Rom interpolation "
          f"(`interpolation=\"{ocfg.interpolation}\"`; bilinear over-estimates the convex value and the "
          "error piles up step by step). The cell is halved until the value changes by < 2 %, then the time "
          "step, down to the env's own 0.5 s (at which the DP holds action and flow over a step exactly as "
          "the env does; the full scale starts there, so only the cell is refined); each level's predicted "
          f"cost is capped at {S['converge_seconds']:.0f} s. `scheme=\"split\"` (min over actions on the nodes, "
          "then one interpolation per node; the direct update near the bounds, the goal and dry nodes) computes "
          "the same step about 6x faster at 0.625 m, so its tables (below, where solved) reach finer cells.", ""]
    for f, rows in conv.items():
        r0 = oracle[f][0]
        md += [f"**{PRETTY[f]}**, episode 0 (start ({r0['start'][0]:.1f}, {r0['start'][1]:.1f}), goal "
               f"({r0['goal'][0]:.1f}, {r0['goal'][1]:.1f}), t0 = {r0['t0']:.1f} s; {_limits(rows, S)}): "
               + ("converged" if rows[-1]["converged"] else "**not converged within the limits**"), ""]
        md += _convergence_table(rows) + [""]
    for label, tables in (others or {}).items():
        interp, _, scheme = label.partition("_")
        md += [f"Cross-check with `interpolation=\"{interp}\"`" + (f", `scheme=\"{scheme}\"`" if scheme else "")
               + f", same episodes (`scripts/converge_oracle.py --interpolation {interp}"
               + (f" --scheme {scheme}" if scheme else "") + "`):", ""]
        for f, rows in tables.items():
            md += [f"*{PRETTY[f]}* ({_limits(rows, S)}): "
                   + ("converged" if rows[-1]["converged"] else "not converged within the limits"), ""]
            md += _convergence_table(rows) + [""]
    if others:
        md += _side_by_side(conv, others, cylinders)
    md += [f"Oracle rollouts use `OracleConfig(cell={ocfg.cell:g}, time_step={ocfg.time_step:g}, "
           f"interpolation={ocfg.interpolation!r})` with a "
           f"{100 * ocfg.rollout_margin:.0f} % deadline reserve; mean DP solve "
           + ", ".join(f"{PRETTY[f]} {np.mean([r['oracle_solve_s'] for r in oracle[f]]):.1f} s"
                       for f in cylinders) + " per episode.", ""]
    return md


def oracle_only(a, S, scale_name, out, cylinders, k_spec, notes) -> int:
    """--oracle-only: the oracle's part, compared with the controllers of an existing paper_records.json."""
    from khalasi_policy.evaluate import load_flow

    prev = out / "paper_records.json"
    records = []
    if prev.exists():
        blob = json.loads(prev.read_text())
        if blob.get("seed") == a.seed:
            records = blob["records"]
    saved = out / "oracle_records.json"
    blob = json.loads(saved.read_text()) if a.reuse_oracle and saved.exists() else {}
    if blob.get("scale") == scale_name and blob.get("seed") == a.seed:
        # The oracle does not depend on the controllers: re-render its tables next to
        # a newer paper_records.json without solving again.
        oracle, conv, total = blob["oracle"], blob["oracle_convergence"], blob["total_s"]
        others = {k[len("oracle_convergence_"):]: v for k, v in blob.items() if k.startswith("oracle_convergence_")}
        ocfg = rollout_oracle_config(a.quick)
        print(f"reusing the oracle solved in {saved} ({total:.0f} s then)", file=sys.stderr)
    else:
        if a.reuse_oracle:
            print(f"--reuse-oracle: no {scale_name}-scale, seed-{a.seed} oracle in {saved}; solving", file=sys.stderr)
        t0 = time.perf_counter()
        flows = {f: load_flow(f) for f in cylinders}
        oracle, conv, ocfg = run_oracle(flows, cylinders, S, a.seed, a.quick)
        others = {}
        total = time.perf_counter() - t0
    md = [f"# The energy oracle ({scale_name} scale, seed {a.seed})", "",
          f"Generated by `scripts/paper.py --oracle-only{' --quick' if a.quick else ''}"
          f"{' --scale ' + scale_name if scale_name not in ('full', 'quick') else ''}` in {total:.0f} s "
          f"(the oracle's cost, separate from the evaluation). Same episodes (seeds) as `paper.md`'s Table II; "
          f"controllers' energies on them from `{prev.name}`" + ("" if records else " (absent: oracle rows only)")
          + ".", "", "## Thrust impulse on the oracle's episodes (N s)", "",
          "| | " + " | ".join(PRETTY[f] for f in cylinders) + " |", "|---|" + "---:|" * len(cylinders)]
    n = S["oracle"]
    specs = sorted({r["controller"] for r in records})
    for spec in specs:
        md.append(f"| {spec} | " + " | ".join(
            f"{pm(*energy_stats(select(records, spec, f, 'vertical', n))[:2])} "
            f"({sum(r['success'] for r in select(records, spec, f, 'vertical', n))}/"
            f"{len(select(records, spec, f, 'vertical', n))} reached)" for f in cylinders) + " |")
    md += oracle_rows(oracle, records, k_spec, cylinders) + [""]
    md += converged_bounds(oracle, conv, others, records, specs, cylinders)
    md += convergence_section(oracle, conv, ocfg, cylinders, S, others)
    (out / "oracle.md").write_text("\n".join(md) + "\n")
    (out / "oracle_records.json").write_text(json.dumps(
        {"scale": scale_name, "seed": a.seed, "notes": notes, "total_s": total, "oracle": oracle,
         "oracle_convergence": conv, **{f"oracle_convergence_{k}": v for k, v in others.items()}}, default=float))
    print(f"wrote {out}/oracle.md and oracle_records.json in {total:.0f} s", file=sys.stderr)
    return 0


# ---- main ---------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few episodes of everything (CI smoke test)")
    ap.add_argument("--scale", choices=sorted(SCALES), default=None, help="episode counts (default full; --quick = quick)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default results, or results/quick)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-oracle", action="store_true", help="skip the energy oracle (its cost is separate)")
    ap.add_argument("--oracle-only", action="store_true",
                    help="only the oracle: <out>/oracle.md, compared with <out>/paper_records.json if present")
    ap.add_argument("--reuse-oracle", action="store_true",
                    help="with --oracle-only: re-render from <out>/oracle_records.json (same scale and seed) "
                         "instead of solving again")
    ap.add_argument("--khalasi", default="khalasi", help="shipped policy name or path")
    ap.add_argument("--naive", default="naive", help="shipped policy name or path")
    ap.add_argument("--cylinders", nargs="+", default=list(CYLINDERS), choices=CYLINDERS,
                    help="subset of the cylinder flows (default all three)")
    ap.add_argument("--no-general", action="store_true", help="skip the generalisation flows")
    ap.add_argument("--allow-standin", action="store_true",
                    help="use the go-to-goal controller for a policy that cannot be loaded (pipeline tests)")
    a = ap.parse_args(argv)
    scale_name = "quick" if a.quick else (a.scale or "full")
    S = SCALES[scale_name]
    out = a.out or (REPO / "results" / ("quick" if a.quick else ""))
    out.mkdir(parents=True, exist_ok=True)

    import torch
    torch.set_num_threads(1)
    from khalasi_policy.evaluate import flow_label, load_flow, run_jobs

    t_all = time.perf_counter()
    timings = {}
    notes = []
    k_spec, k_label, note = resolve_policy("khalasi", a.khalasi, a.allow_standin)
    notes.append(note)
    n_spec, n_label, note = resolve_policy("naive", a.naive, a.allow_standin)
    notes.append(note)

    cylinders = tuple(f for f in CYLINDERS if f in a.cylinders)
    if a.oracle_only:
        return oracle_only(a, S, scale_name, out, cylinders, k_spec, notes)
    t = time.perf_counter()
    flows = {f: load_flow(f) for f in cylinders}
    skipped: list = []
    gspecs = [] if a.no_general else general_flows(skipped)
    gflows = {flow_label(s): load_flow(s) for s in gspecs}
    timings["load flows"] = time.perf_counter() - t

    # ---- the evaluation jobs (parallel) -------------------------------------------------------
    jobs, episodes = [], {}
    for f in cylinders:
        for lay in LAYOUTS:
            jobs.append((k_spec, f, lay))
            episodes[jobs[-1]] = S[lay] if lay != "vertical" else max(S["vertical"], S["energy"])
        for spec in ("astar", "astar_fixed", n_spec):
            job = (spec, f, "vertical")
            if job not in episodes:
                jobs.append(job)
                episodes[job] = S["energy"]
    for s in gspecs:
        jobs.append((k_spec, s, "random"))
        episodes[jobs[-1]] = S["general"]
    t = time.perf_counter()
    records, timing = run_jobs(jobs, episodes, a.seed, a.workers, S["chunk"], desc="paper: episodes")
    timings["evaluation episodes"] = time.perf_counter() - t
    n_eval_episodes = len(records)

    # trajectories for the figures (the first episodes of the same jobs: same seeds, same episodes)
    tjobs = [(k_spec, f, "vertical") for f in cylinders] + [(k_spec, s, "random") for s in gspecs]
    tep = {j: (S["traj"] if j[2] == "vertical" else S["traj_general"]) for j in tjobs}
    t = time.perf_counter()
    trecs, _ = run_jobs(tjobs, tep, a.seed, a.workers, S["chunk"], trajectories=True, desc="paper: trajectories")
    timings["trajectory episodes"] = time.perf_counter() - t

    # ---- the oracle (sequential, reported separately) ------------------------------------------
    oracle, conv, ocfg = {}, {}, None
    if not a.no_oracle:
        t = time.perf_counter()
        oracle, conv, ocfg = run_oracle(flows, cylinders, S, a.seed, a.quick)
        timings["oracle (rollouts + convergence)"] = time.perf_counter() - t

    # ---- write everything --------------------------------------------------------------------
    md = [f"# Khalasi: the paper's evaluation on our code ({scale_name} scale)", "",
          f"Generated by `scripts/paper.py{' --quick' if a.quick else (' --scale ' + scale_name if scale_name != 'full' else '')}` (seed {a.seed}, {a.workers} workers). "
          "Every number below is measured by this run; the paper's are quoted for comparison only.", "",
          "Controllers: " + "; ".join(notes) + "; A*: `AStarController()` (5 m graph, cheapest of four "
          "through-water speeds per edge, replanned every step on the current flow; the efficiencies use it); "
          "A* constant speed: the same planner with one 0.6 m/s level (edge energy proportional to time), "
          "a reference row.", ""]

    # Table I
    md += ["## Table I: navigation success (Khalasi)", "",
           "| environment | " + " | ".join(PRETTY[lay] for lay in LAYOUTS) + " | paper (V / L / grid) |",
           "|---|" + "---:|" * len(LAYOUTS) + "---|"]
    table1 = {}
    for f in cylinders:
        cells = []
        for lay in LAYOUTS:
            rs = [r for r in select(records, k_spec, f, lay) if r.get("spawn_valid", True)]
            rs = rs[:S[lay]]
            table1[(f, lay)] = (success_rate(rs), len(rs))
            cells.append(f"{pct(success_rate(rs))} (n={len(rs)})")
        p = PAPER_TABLE1[f]
        md.append(f"| {PRETTY[f]} | " + " | ".join(cells) + f" | {p[0]} % / {p[1]} % / {p[2]} % |")
    md += ["", "Grid spawn: 100 points x 5 flow initialisations at full scale (points with no water excluded).", ""]

    # Table II
    md += ["## Table II: energy (thrust impulse, N s, mean ± std over successful episodes)", "",
           f"The first {S['energy']} vertical-spawn episodes of each flow (identical start, goal and flow phase "
           "for every controller); n = successes. Efficiency = (baseline − Khalasi) / baseline, "
           "mean efficiency = mean of the two (the paper's definition).", "",
           "| | " + " | ".join(PRETTY[f] for f in cylinders) + " |", "|---|" + "---:|" * len(cylinders)]
    t2 = {}
    for role, spec in (("Khalasi", k_spec), ("A* (graph based)", "astar"), ("Naive RL", n_spec),
                       ("A*, constant 0.6 m/s (reference)", "astar_fixed")):
        cells = []
        for f in cylinders:
            m, s, n = energy_stats(select(records, spec, f, "vertical", S["energy"]))
            t2[(role, f)] = m
            cells.append(f"{pm(m, s)} (n={n})")
        label = {"Khalasi": k_label, "Naive RL": n_label}.get(role, role)
        md.append(f"| {label} | " + " | ".join(cells) + " |")
    cells_eff = {"vs A*": [], "vs naive RL": [], "mean efficiency": []}
    for f in cylinders:
        ea = efficiency(t2[("A* (graph based)", f)], t2[("Khalasi", f)])
        en = efficiency(t2[("Naive RL", f)], t2[("Khalasi", f)])
        cells_eff["vs A*"].append(pct(ea))
        cells_eff["vs naive RL"].append(pct(en))
        cells_eff["mean efficiency"].append(pct(np.nanmean([ea, en]) if np.isfinite([ea, en]).any() else np.nan))
    for k, v in cells_eff.items():
        md.append(f"| {'mean efficiency' if k == 'mean efficiency' else 'efficiency ' + k} | " + " | ".join(v) + " |")
    if oracle:
        md += oracle_rows(oracle, records, k_spec, cylinders)
    md += ["", "Success of the same episodes: " + "; ".join(
        f"{PRETTY[f]}: Khalasi {pct(success_rate(select(records, k_spec, f, 'vertical', S['energy'])))}, "
        f"A* {pct(success_rate(select(records, 'astar', f, 'vertical', S['energy'])))}, "
        f"naive {pct(success_rate(select(records, n_spec, f, 'vertical', S['energy'])))}" for f in cylinders) + ".",
        "", "Electrical energy (kJ, same episodes): " + "; ".join(
        f"{PRETTY[f]}: " + ", ".join(
            f"{lab} {pm(*(np.array(energy_stats(select(records, sp, f, 'vertical', S['energy']), 'electrical')[:2]) / 1e3), 2)}"
            for lab, sp in (("Khalasi", k_spec), ("A*", "astar"), ("naive", n_spec))) for f in cylinders) + ".",
        "", "Paper (its own energy units): " + "; ".join(
        f"{PRETTY[f]}: Khalasi {p[0][0]} ± {p[0][1]}, graph {p[1][0]} ± {p[1][1]}, RL {p[2][0]} ± {p[2][1]}, "
        f"mean efficiency {p[3]} %" for f, p in PAPER_TABLE2.items()) + ".", ""]

    if conv:
        md += convergence_section(oracle, conv, ocfg, cylinders, S)

    # Fig. 5
    by_job = {}
    for r in trecs:
        by_job.setdefault(r["flow"], []).append(r)
    fig_trajectories(out / "fig5_trajectories.png", flows, {f: by_job.get(f, []) for f in cylinders},
                     lambda k, rs: f"{PRETTY[k]}: {sum(r['success'] for r in rs)}/{len(rs)} reached, "
                                   + ", ".join(f"{r['thrust_impulse']:.0f}" for r in rs) + " N s")
    md += ["## Fig. 5: sample trajectories (Khalasi), coloured by the thrust impulse of each step", "",
           "![Fig. 5](fig5_trajectories.png)", "", "Background: flow speed at the first episode's start.", ""]

    # Fig. 6
    maps = {f: grid_maps(select(records, k_spec, f, "grid"), f) for f in cylinders}
    fig_grid(out / "fig6_grid.png", maps, flows[cylinders[0]].bounds)
    md += ["## Fig. 6: 10 x 10 spawn grid, target (290, 50)", "", "![Fig. 6](fig6_grid.png)", "",
           f"Per point: success over its flow initialisations and mean thrust impulse of the successes "
           f"({S['grid']} episodes per flow; {'all 100 points x 5 initialisations' if S['grid'] >= 500 else ('each of the 100 points once' if S['grid'] >= 100 else 'quick scale: only the first points')}).", ""]

    # generalisation
    md += ["## Generalisation: unseen flows, random spawn (start and goal >= 50 m apart)", "",
           "| flow | episodes | success | thrust impulse (N s) | paper |", "|---|---:|---:|---:|---|"]
    paper_g = {"double_gyre": "95 %", "quad_gyre": "95 %", "noaa_rtofs_washington_2024-10": "98 % (their NOAA region)"}
    for s in gspecs:
        lab = flow_label(s)
        rs = select(records, k_spec, lab, "random")
        md.append(f"| {PRETTY.get(lab, lab)} | {len(rs)} | {pct(success_rate(rs))} | {pm(*energy_stats(rs)[:2])} | "
                  f"{paper_g.get(lab, '–')} |")
    for name, why in skipped:
        md.append(f"| {name} | skipped | – | – | {why} |")
    gby = {}
    for r in trecs:
        if r["layout"] == "random":
            gby.setdefault(r["flow"], []).append(r)
    if gflows:
        fig_trajectories(out / "fig7_generalisation.png", gflows, gby,
                         lambda k, rs: f"{PRETTY.get(k, k)}: {sum(r['success'] for r in rs)}/{len(rs)} reached",
                         colour="outcome", ncols=2)
        md += ["", "![Generalisation](fig7_generalisation.png)", "",
               "Ocean samples: `load_netcdf_flow(refine=2, time_refine=2, rescale_to=(300 m, 0.8 m/s))`, the "
               "paper's 2x refinement on the training flows' scale. Green: reached; red: failed.", ""]

    total = time.perf_counter() - t_all
    md += ["## Cost of this run", "", "| part | seconds |", "|---|---:|"]
    md += [f"| {k} | {v:.0f} |" for k, v in timings.items()]
    md += [f"| total | {total:.0f} |", "",
           f"{n_eval_episodes} evaluation episodes + {len(trecs)} trajectory episodes on "
           f"{platform.machine()} with {os.cpu_count()} CPUs (load average at the end "
           f"{os.getloadavg()[0]:.1f}), {a.workers} worker processes."]
    if "astar_replan_ms_mean" in timing:
        md.append(f"A* replans: {timing['astar_replan_ms_mean']:.2f} ms mean, {timing['astar_replan_ms_p95']:.2f} ms "
                  f"p95 ({timing['astar_replans']} replans, flow sampling included).")
    (out / "paper.md").write_text("\n".join(md) + "\n")
    blob = {"scale": scale_name, "seed": a.seed, "notes": notes, "skipped": skipped, "timings": timings,
            "total_s": total, "records": records,
            "oracle": {f: rs for f, rs in oracle.items()}, "oracle_convergence": conv}
    (out / "paper_records.json").write_text(json.dumps(blob, default=float))
    print(f"wrote {out}/paper.md, paper_records.json and figures in {total:.0f} s", file=sys.stderr)
    return 0


def _change(c):
    return "–" if not np.isfinite(c) else f"{100 * c:.1f} %"


def _ratio(khalasi_recs, oracle_recs):
    """Mean of Khalasi's impulse / the oracle bound over the oracle's episodes Khalasi reached."""
    by_ep = {r["episode_index"]: r for r in khalasi_recs}
    rat = [by_ep[o["episode_index"]]["thrust_impulse"] / o["oracle_value"] for o in oracle_recs
           if o["episode_index"] in by_ep and by_ep[o["episode_index"]]["success"] and o["oracle_value"] > 0]
    return f"{np.mean(rat):.1f} x (n={len(rat)})" if rat else "n/a"


if __name__ == "__main__":
    raise SystemExit(main())
