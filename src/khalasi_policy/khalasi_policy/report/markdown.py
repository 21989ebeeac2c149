"""The report's markdown: ``paper.md`` (Tables I and II, the figures' captions, generalisation, cost) and the
oracle's sections (its rows in Table II, the converged bound, the convergence tables)."""
from __future__ import annotations

import os
import platform

import numpy as np

from .settings import LAYOUTS, PAPER_TABLE1, PAPER_TABLE2, PRETTY
from .stats import efficiency, energy_stats, fmt_change, pct, pm, ratio_to_bound, select, success_rate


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
            ratio_to_bound(select(records, k_spec, f, "vertical"), oracle[f]) for f in cylinders) + " |"]


def converged_bounds(oracle, conv, others, records, specs, cylinders) -> list[str]:
    """Episode 0's lower bound from the finest converged table, beside what each controller spent there.

    The rollout rows above use the coarse rollout cell; this is the bound the convergence tables support.
    A flow with no converged table says so and shows its finest value, which is then not a proven bound."""
    tables = all_tables(conv, others)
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
                         f"change {fmt_change(r['change'])})")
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
                  f"{r['headings']} | {r['value_Ns']:.1f} | {fmt_change(r['change'])} | {r['seconds']:.1f} |")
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


def all_tables(conv, others) -> dict:
    """The records' own convergence tables (bicubic, direct) and the cross-check schemes', by label."""
    return {"bicubic": conv, **(others or {})}


def _side_by_side(conv, others, cylinders) -> list[str]:
    """Every table's value per cell, one column per scheme: where the schemes agree, and how far each went."""
    tables = all_tables(conv, others)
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


def _electrical_kj(rs) -> str:
    mean, std, _ = energy_stats(rs, "electrical")
    return pm(mean / 1e3, std / 1e3, 2)


def paper_markdown(*, scale_name: str, seed: int, workers: int, quick: bool, notes: list, k_spec: str, k_label: str,
                   n_spec: str, n_label: str, records: list, trecs: list, S: dict, cylinders, oracle: dict,
                   conv: dict, ocfg, gspecs: list, skipped: list, has_general_figure: bool, timings: dict,
                   total: float, n_eval_episodes: int, timing: dict) -> list[str]:
    """``paper.md`` (as lines) from the records of one run (see :func:`khalasi_policy.report.run.run_paper`)."""
    from khalasi_policy.evaluate import flow_label

    flag = " --quick" if quick else (" --scale " + scale_name if scale_name != "full" else "")
    md = [f"# Khalasi: the paper's evaluation on our code ({scale_name} scale)", "",
          f"Generated by `scripts/paper.py{flag}` (seed {seed}, {workers} workers). "
          "Every number below is measured by this run; the paper's are quoted for comparison only.", "",
          "Controllers: " + "; ".join(notes) + "; A*: `AStarController()` (5 m graph, cheapest of four "
          "through-water speeds per edge, replanned every step on the current flow; the efficiencies use it); "
          "A* constant speed: the same planner with one 0.6 m/s level (edge energy proportional to time), "
          "a reference row.", ""]

    # Table I
    md += ["## Table I: navigation success (Khalasi)", "",
           "| environment | " + " | ".join(PRETTY[lay] for lay in LAYOUTS) + " | paper (V / L / grid) |",
           "|---|" + "---:|" * len(LAYOUTS) + "---|"]
    for f in cylinders:
        cells = []
        for lay in LAYOUTS:
            rs = [r for r in select(records, k_spec, f, lay) if r.get("spawn_valid", True)]
            rs = rs[:S[lay]]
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
            f"{lab} {_electrical_kj(select(records, sp, f, 'vertical', S['energy']))}"
            for lab, sp in (("Khalasi", k_spec), ("A*", "astar"), ("naive", n_spec))) for f in cylinders) + ".",
        "", "Paper (its own energy units): " + "; ".join(
        f"{PRETTY[f]}: Khalasi {p[0][0]} ± {p[0][1]}, graph {p[1][0]} ± {p[1][1]}, RL {p[2][0]} ± {p[2][1]}, "
        f"mean efficiency {p[3]} %" for f, p in PAPER_TABLE2.items()) + ".", ""]

    if conv:
        md += convergence_section(oracle, conv, ocfg, cylinders, S)

    # Fig. 5
    md += ["## Fig. 5: sample trajectories (Khalasi), coloured by the thrust impulse of each step", "",
           "![Fig. 5](fig5_trajectories.png)", "", "Background: flow speed at the first episode's start.", ""]

    # Fig. 6
    grid_cover = ("all 100 points x 5 initialisations" if S["grid"] >= 500 else
                  "each of the 100 points once" if S["grid"] >= 100 else "quick scale: only the first points")
    md += ["## Fig. 6: 10 x 10 spawn grid, target (290, 50)", "", "![Fig. 6](fig6_grid.png)", "",
           f"Per point: success over its flow initialisations and mean thrust impulse of the successes "
           f"({S['grid']} episodes per flow; {grid_cover}).", ""]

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
    if has_general_figure:
        md += ["", "![Generalisation](fig7_generalisation.png)", "",
               "Ocean samples: `load_netcdf_flow(refine=2, time_refine=2, rescale_to=(300 m, 0.8 m/s))`, the "
               "paper's 2x refinement on the training flows' scale. Green: reached; red: failed.", ""]

    md += ["## Cost of this run", "", "| part | seconds |", "|---|---:|"]
    md += [f"| {k} | {v:.0f} |" for k, v in timings.items()]
    md += [f"| total | {total:.0f} |", "",
           f"{n_eval_episodes} evaluation episodes + {len(trecs)} trajectory episodes on "
           f"{platform.machine()} with {os.cpu_count()} CPUs (load average at the end "
           f"{os.getloadavg()[0]:.1f}), {workers} worker processes."]
    if "astar_replan_ms_mean" in timing:
        md.append(f"A* replans: {timing['astar_replan_ms_mean']:.2f} ms mean, {timing['astar_replan_ms_p95']:.2f} ms "
                  f"p95 ({timing['astar_replans']} replans, flow sampling included).")
    return md


def oracle_markdown(*, scale_name: str, seed: int, quick: bool, total: float, prev_name: str, records: list,
                    oracle: dict, conv: dict, others: dict, ocfg, S: dict, cylinders, k_spec: str) -> list[str]:
    """``oracle.md`` (as lines): the oracle's tables next to the controllers' energies on the same episodes."""
    md = [f"# The energy oracle ({scale_name} scale, seed {seed})", "",
          f"Generated by `scripts/paper.py --oracle-only{' --quick' if quick else ''}"
          f"{' --scale ' + scale_name if scale_name not in ('full', 'quick') else ''}` in {total:.0f} s "
          f"(the oracle's cost, separate from the evaluation). Same episodes (seeds) as `paper.md`'s Table II; "
          f"controllers' energies on them from `{prev_name}`" + ("" if records else " (absent: oracle rows only)")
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
    return md
