"""The report's orchestration: which episodes run (through one evaluation call), the oracle, then files.

:func:`run_paper` is the whole ``paper.md`` run; it takes the evaluation call
(``run_jobs(jobs, episodes, seed, workers, chunk, trajectories=False, desc=...)
-> (records, timing)``, by default :func:`khalasi_policy.evaluate.run_jobs`), so
another execution backend only passes its own.  :func:`main` is the command line
(``scripts/paper.py``).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Callable

from ..readme_results import refresh_after_paper
from .figures import fig_grid, fig_trajectories
from .markdown import oracle_markdown, paper_markdown
from .settings import CYLINDERS, LAYOUTS, OCEAN_FILES, PRETTY, SCALES
from .stats import grid_maps, select


def ocean_dir(repo: Path) -> Path:
    return Path(os.environ.get("KHALASI_OCEAN_DATA", repo.parent / "shared" / "data" / "ocean"))


def resolve_policy(role: str, spec: str, allow_standin: bool, repo: Path):
    """(controller spec for the jobs, label for the tables, note)."""
    from khalasi_policy.policy import PolicyLoadError, load_policy

    try:
        pol = load_policy(spec)
        return spec, role, f"{role}: `{pol.path.relative_to(repo) if pol.path.is_relative_to(repo) else pol.path}`"
    except PolicyLoadError as e:
        if not allow_standin:
            raise SystemExit(f"paper.py: cannot load the {role} policy ({e}); pass --{role} PATH "
                             f"or --allow-standin for a pipeline test") from None
        return "go_to_goal", f"{role} (stand-in: go_to_goal)", \
            f"{role}: **stand-in go-to-goal controller** (policy not loadable: {e})"


def general_flows(skipped: list, repo: Path):
    """Generalisation flow specs that load, appending (spec, reason) of the others to ``skipped``."""
    from khalasi_policy.evaluate import load_flow

    specs = ["double_gyre", "quad_gyre"]
    d = ocean_dir(repo)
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


# ---- the oracle ---------------------------------------------------------------------------------
def rollout_oracle_config(quick: bool):
    """The discretisation of the oracle's rollouts (coarser for --quick)."""
    from khalasi_policy.oracle import OracleConfig
    return OracleConfig() if not quick else OracleConfig(cell=5.0, time_step=5.0)


def run_oracle(flows, cylinders, S, seed: int, quick: bool):
    """Oracle rollouts (first S['oracle'] vertical episodes) and the convergence table of episode 0, per flow."""
    from khalasi_policy.oracle import OracleConfig, OracleController, converge_oracle
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.evaluation import evaluate_controller

    ocfg = rollout_oracle_config(quick)
    # Full scale starts at the env's own time step (0.5 s), so only the cell is refined (5 -> 2.5 ->
    # 1.25 m) and there is no time-step error left to converge.
    start_cfg = OracleConfig(cell=5.0, time_step=0.5) if not quick else OracleConfig(cell=10.0, time_step=5.0)
    horizon = EnvConfig().max_steps * EnvConfig().dt
    oracle, conv = {}, {}
    for f in cylinders:
        ctl = OracleController(ocfg)
        t = time.perf_counter()
        recs = evaluate_controller(ctl, flows[f], "vertical", S["oracle"], seed=seed)
        for r, v, sec in zip(recs, ctl.values, ctl.solve_seconds):
            r.update(oracle_value=float(v), oracle_solve_s=float(sec), controller="oracle", flow=f, layout="vertical")
        print(f"oracle {f}: {len(recs)} episodes in {time.perf_counter() - t:.0f} s", file=sys.stderr, flush=True)
        oracle[f] = recs
        r0 = recs[0]
        conv[f], _ = converge_oracle(flows[f], r0["start"], r0["goal"], r0["t0"], horizon, start_cfg,
                                     max_seconds=S["converge_seconds"], max_levels=S["converge_levels"],
                                     progress=True)
    return oracle, conv, ocfg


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
    md = oracle_markdown(scale_name=scale_name, seed=a.seed, quick=a.quick, total=total, prev_name=prev.name,
                         records=records, oracle=oracle, conv=conv, others=others, ocfg=ocfg, S=S,
                         cylinders=cylinders, k_spec=k_spec)
    (out / "oracle.md").write_text("\n".join(md) + "\n")
    (out / "oracle_records.json").write_text(json.dumps(
        {"scale": scale_name, "seed": a.seed, "notes": notes, "total_s": total, "oracle": oracle,
         "oracle_convergence": conv, **{f"oracle_convergence_{k}": v for k, v in others.items()}}, default=float))
    print(f"wrote {out}/oracle.md and oracle_records.json in {total:.0f} s", file=sys.stderr)
    return 0


# ---- the paper run -------------------------------------------------------------------------------
def evaluation_jobs(k_spec: str, n_spec: str, cylinders, gspecs, S: dict):
    """The evaluation jobs ``(controller spec, flow, layout)`` and their episode counts."""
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
    return jobs, episodes


def run_paper(a: argparse.Namespace, repo: Path, run_jobs: Callable | None = None) -> int:
    """The whole run for parsed arguments ``a``: evaluation through ``run_jobs``, the oracle, figures, markdown."""
    scale_name = "quick" if a.quick else (a.scale or "full")
    S = SCALES[scale_name]
    out = a.out or (repo / "results" / ("quick" if a.quick else ""))
    out.mkdir(parents=True, exist_ok=True)

    import torch
    torch.set_num_threads(1)
    from khalasi_policy.evaluate import flow_label, load_flow
    if run_jobs is None:
        from khalasi_policy.evaluate import run_jobs

    t_all = time.perf_counter()
    timings = {}
    notes = []
    k_spec, k_label, note = resolve_policy("khalasi", a.khalasi, a.allow_standin, repo)
    notes.append(note)
    n_spec, n_label, note = resolve_policy("naive", a.naive, a.allow_standin, repo)
    notes.append(note)

    cylinders = tuple(f for f in CYLINDERS if f in a.cylinders)
    if a.oracle_only:
        rc = oracle_only(a, S, scale_name, out, cylinders, k_spec, notes)
        refresh_after_paper(out, repo)      # the README's results summary, when out is the committed results/
        return rc
    t = time.perf_counter()
    flows = {f: load_flow(f) for f in cylinders}
    skipped: list = []
    gspecs = [] if a.no_general else general_flows(skipped, repo)
    gflows = {flow_label(s): load_flow(s) for s in gspecs}
    timings["load flows"] = time.perf_counter() - t

    # the evaluation jobs (parallel)
    jobs, episodes = evaluation_jobs(k_spec, n_spec, cylinders, gspecs, S)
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

    # the oracle (sequential, reported separately)
    oracle, conv, ocfg = {}, {}, None
    if not a.no_oracle:
        t = time.perf_counter()
        oracle, conv, ocfg = run_oracle(flows, cylinders, S, a.seed, a.quick)
        timings["oracle (rollouts + convergence)"] = time.perf_counter() - t

    # figures
    by_job = {}
    for r in trecs:
        by_job.setdefault(r["flow"], []).append(r)
    fig_trajectories(out / "fig5_trajectories.png", flows, {f: by_job.get(f, []) for f in cylinders},
                     lambda k, rs: f"{PRETTY[k]}: {sum(r['success'] for r in rs)}/{len(rs)} reached, "
                                   + ", ".join(f"{r['thrust_impulse']:.0f}" for r in rs) + " N s")
    maps = {f: grid_maps(select(records, k_spec, f, "grid"), f) for f in cylinders}
    fig_grid(out / "fig6_grid.png", maps, flows[cylinders[0]].bounds)
    gby = {}
    for r in trecs:
        if r["layout"] == "random":
            gby.setdefault(r["flow"], []).append(r)
    if gflows:
        fig_trajectories(out / "fig7_generalisation.png", gflows, gby,
                         lambda k, rs: f"{PRETTY.get(k, k)}: {sum(r['success'] for r in rs)}/{len(rs)} reached",
                         colour="outcome", ncols=2)

    total = time.perf_counter() - t_all
    md = paper_markdown(scale_name=scale_name, seed=a.seed, workers=a.workers, quick=a.quick, notes=notes,
                        k_spec=k_spec, k_label=k_label, n_spec=n_spec, n_label=n_label, records=records,
                        trecs=trecs, S=S, cylinders=cylinders, oracle=oracle, conv=conv, ocfg=ocfg, gspecs=gspecs,
                        skipped=skipped, has_general_figure=bool(gflows), timings=timings, total=total,
                        n_eval_episodes=n_eval_episodes, timing=timing)
    (out / "paper.md").write_text("\n".join(md) + "\n")
    blob = {"scale": scale_name, "seed": a.seed, "notes": notes, "skipped": skipped, "timings": timings,
            "total_s": total, "records": records,
            "oracle": {f: rs for f, rs in oracle.items()}, "oracle_convergence": conv}
    (out / "paper_records.json").write_text(json.dumps(blob, default=float))
    print(f"wrote {out}/paper.md, paper_records.json and figures in {total:.0f} s", file=sys.stderr)
    if a.generalisation:    # issue 17's benchmark and robustness curves, their own files beside paper.md
        from khalasi_policy.generalisation import run_for_paper
        run_for_paper(k_spec, out, repo, S["general"], a.workers, a.quick)
    refresh_after_paper(out, repo)          # the README's results summary, when out is the committed results/
    return 0


# ---- the command line --------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    from khalasi_msgs_py.cli import CliParser  # one-line usage errors, exit 2

    ap = CliParser(description="Reproduce the paper's tables and figures on our code.")
    ap.add_argument("--quick", action="store_true", help="a few episodes of everything (CI smoke test)")
    ap.add_argument("--scale", choices=sorted(SCALES), default=None,
                    help="episode counts (default full; --quick = quick)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default results, or results/quick)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes, or the CPUs of a local Ray")
    ap.add_argument("--backend", choices=("local", "ray"), default="local",
                    help="evaluation episodes on a process pool or as Ray tasks (pip install -e '.[ray]')")
    ap.add_argument("--address", default=None, help="with --backend ray: the cluster to join (auto, ray://...)")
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
    ap.add_argument("--generalisation", action="store_true",
                    help="also the generalisation benchmark and robustness curves (khalasi_policy.generalisation; "
                         "hours at full scale: A* flies every episode)")
    ap.add_argument("--allow-standin", action="store_true",
                    help="use the go-to-goal controller for a policy that cannot be loaded (pipeline tests)")
    return ap


def main(argv=None, repo: Path | None = None) -> int:
    """``scripts/paper.py``: parse, run.  ``repo`` (default the working directory) holds results/ and ../shared."""
    a = build_parser().parse_args(argv)
    repo = Path.cwd() if repo is None else Path(repo)
    if a.backend == "local" and a.address is None:
        return run_paper(a, repo)
    from functools import partial

    from khalasi_policy.backends import BackendError, check_backend, ray_session
    from khalasi_policy.evaluate import run_jobs
    try:    # one Ray session for both evaluation calls; the same records as the process pool
        check_backend(a.backend, a.address)
        with ray_session(a.address, a.workers if a.workers > 1 else None):
            return run_paper(a, repo, run_jobs=partial(run_jobs, backend="ray", address=a.address))
    except BackendError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
