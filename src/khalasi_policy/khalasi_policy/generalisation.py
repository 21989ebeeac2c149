"""The generalisation benchmark and the robustness curves: fixed episodes outside the training world.

    python -m khalasi_policy.generalisation [--policy khalasi] [--policy FILE.pt ...] [--episodes 100]
        [--workers 2] [--seed 1700] [--cases NAME ...] [--part benchmark|robustness|both]
        [--out results] [--quick]

**The benchmark** (:func:`benchmark_cases`), 100 episodes per case, each case
with its own fixed seeds (episode i: ``seed + 1000 * k + i``, k the case's place in
:data:`CASE_TABLE`, so dropping a case never moves another's episodes):

* unseen flows, random layout (start and goal >= 50 m apart): the double and
  quad gyre and the two ocean samples in ``$KHALASI_OCEAN_DATA`` (default
  ``../shared/data/ocean``), loaded as the paper run loads them
  (:func:`khalasi_policy.evaluate.load_flow`: 2x refined in space and time,
  rescaled to 300 m / 0.8 m/s peak).  A missing file or a flow that does not
  load skips its case, with the reason in the report;
* unseen layouts on the three cylinder wakes: L-shaped and random;
* weak currents: the three wakes at half and a quarter of their inflow speed,
  vertical layout (a policy must not need a helpful current).

Physics of the slower wakes (:func:`weak_wake`): the wake's viscosity is an eddy
viscosity of the channel (``nu = U D / Re`` = 0.05 m^2/s at the shipped 0.5 m/s,
Re 100), and it is kept, so a slower inflow is the same water flowing slower and
the Reynolds number scales with the speed: Re 50 at 0.25 m/s (still shedding,
weaker and slower), Re 25 at 0.125 m/s (below the shedding threshold: a steady
recirculation behind the cylinder).  Keeping nu keeps the lattice relaxation
time at the shipped tau 0.525 (tau depends on nu only), well above
``lbm.MIN_STABLE_TAU`` (0.5167).  Keeping Re 100 instead would need tau 0.5125
at half speed and 0.506 at a quarter: refused by the solver's stability bound
on this lattice.  The oscillating cylinder keeps its motion (amplitude H/6,
period 250 s, peak 0.42 m/s): at a quarter inflow its own motion stirs more
than the inflow carries.  Spin-up is in flow-throughs, so a slower wake spins up
longer; the record length (2000 control steps) is unchanged.

**Controllers** on the same episodes: every ``--policy`` (default the shipped
``khalasi``), evaluated with its own ``policy.env_config`` (observation and GPR
grid, via :func:`khalasi_policy.evaluate.make_controller`), A* (``astar_los``:
full knowledge of the true flow, replanned every step, its waypoint kept in
sight over water; the paper's ``astar`` cuts a coast's corner between its 5 m
nodes and hit land in 6 of the MET sample's first 20 episodes, ``astar_los``
in 1, so it would have called 5 feasible episodes infeasible), go-to-goal at cruise
duty 0.35 (``go_to_goal:0.35``) and the shipped naive policy (``naive``).

**The report** (:func:`case_summary`, pure, on records): an episode A* cannot
finish (or whose spawn had no water) is *infeasible* and reported apart.  Per
case and controller: success over the feasible episodes and over all, the
status counts (failure causes) over the feasible and the infeasible episodes,
and the thrust impulse relative to A*'s on the episodes both reached: the mean
and the median of the per-episode ratios ``impulse / impulse_A*``.  Writes
``<out>/generalisation.md`` (tables), ``generalisation.png`` (success per case
per controller) and ``generalisation_records.json`` (every record, the
summaries, the timings).

**Robustness curves** (``--part robustness``, :func:`robustness_settings`):
each policy on the single cylinder, vertical layout, the same fixed episodes at
sensor noise 0, 0.02, 0.05, 0.1 m/s (``EnvConfig.sensor_noise``, Gaussian per
component) and dropout 0, 0.1, 0.3, 0.5 (``EnvConfig.sensor_dropout``: a step's
measurement is lost with that probability, the flow sim's rule; a lost sample
reaches neither the GPR nor the observation, which reads the reconstruction at
the vessel instead, as the node does).  Per setting: success, mean impulse of
the successes, and the impulse relative to the same policy's noise-free run on
the episodes both reached (the same episode, so the ratio isolates the sensor).
Writes ``<out>/robustness.md``, ``robustness.png`` and ``robustness.json``.

``make generalisation`` runs both alone (``GEN_ARGS``); ``scripts/paper.py
--generalisation`` (``make paper PAPER_ARGS=--generalisation``) runs them after
the paper's tables into the same folder, at the paper scale's episode count
per case.  ``--quick`` runs 3 episodes per case (and setting) of at most 300 steps into
``results/quick`` (a pipeline test; its files say so); the full scale is
thousands of A* episodes (see the cost section of the report) and is run
separately, e.g. ``nice -n 10``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from .chunk_store import ChunkStore

BENCHMARK_SEED = 1700          # disjoint from the paper run's seed 0 and the selection's episodes
ROBUSTNESS_SEED = 1900
EPISODES = 100
REFERENCE = "astar_los"        # full knowledge: what it cannot finish is infeasible
BASELINES = ("astar_los", "go_to_goal:0.35", "naive")
WAKES = ("oscillating_cylinder", "single_cylinder", "double_cylinder")
OCEAN_FILES = ("met_arctic20km_2017-02.nc", "noaa_rtofs_washington_2024-10.nc")
NOISE_LEVELS = (0.0, 0.02, 0.05, 0.1)       # m/s
DROPOUT_LEVELS = (0.0, 0.1, 0.3, 0.5)
QUICK = {"episodes": 3, "max_steps": 300}
CASE_SEED_STRIDE = 1000        # case k's episode i has seed base + 1000 k + i


@dataclass(frozen=True)
class Case:
    """One benchmark case: a flow, a spawn layout and the episodes' seed."""

    name: str
    group: str                 # "unseen flow", "unseen layout", "weak current"
    flow: str                  # a shipped flow name or an ocean sample's file name
    layout: str
    seed: int
    inflow_fraction: float = 1.0   # < 1: the wake at that fraction of its inflow speed (weak_wake)


def _case_table(seed: int = BENCHMARK_SEED) -> tuple[Case, ...]:
    rows = [("unseen flow", f, "random", 1.0) for f in ("double_gyre", "quad_gyre", *OCEAN_FILES)]
    rows += [("unseen layout", w, lay, 1.0) for lay in ("l_shaped", "random") for w in WAKES]
    rows += [("weak current", w, "vertical", frac) for frac in (0.5, 0.25) for w in WAKES]
    out = []
    for k, (group, flow, layout, frac) in enumerate(rows):
        stem = Path(flow).stem
        name = f"{stem}/{layout}" if frac == 1.0 else f"{stem}@{frac:g}U/{layout}"
        out.append(Case(name, group, flow, layout, seed + CASE_SEED_STRIDE * k, frac))
    return tuple(out)


CASE_TABLE = _case_table()


def ocean_dir(repo: Path | None = None) -> Path:
    """Where the ocean samples are: ``$KHALASI_OCEAN_DATA``, else ``../shared/data/ocean`` of ``repo`` (the cwd)."""
    repo = Path.cwd() if repo is None else Path(repo)
    return Path(os.environ.get("KHALASI_OCEAN_DATA", repo.parent / "shared" / "data" / "ocean"))


def benchmark_cases(names=None, seed: int = BENCHMARK_SEED, ocean: Path | None = None):
    """(cases to run, [(case name, reason skipped)]): ``names`` selects a subset of :data:`CASE_TABLE`."""
    table = _case_table(seed)
    known = {c.name for c in table}
    if names:
        bad = [n for n in names if n not in known]
        if bad:
            raise ValueError(f"unknown case(s) {bad}; the cases are {sorted(known)}")
    ocean = ocean_dir() if ocean is None else Path(ocean)
    cases, skipped = [], []
    for c in table:
        if names and c.name not in names:
            continue
        if c.flow in OCEAN_FILES and not (ocean / c.flow).exists():
            skipped.append((c.name, f"{c.flow} not found in {ocean}"))
            continue
        cases.append(c)
    return cases, skipped


def weak_wake_config(name: str, fraction: float):
    """The :class:`CylinderFlowConfig` of wake ``name`` at ``fraction`` of its inflow speed, viscosity kept.

    Raises ValueError where the lattice cannot take it (the solver's own checks).
    """
    from khalasi_flow_sim.flows import CYLINDER_FLOWS
    from khalasi_flow_sim.lbm import CylinderFlowConfig

    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"inflow fraction must be in (0, 1], got {fraction}")
    base = CylinderFlowConfig(layout=CYLINDER_FLOWS[name])
    return replace(base, inflow_speed=base.inflow_speed * fraction, reynolds=base.reynolds * fraction)


def weak_wake(name: str, fraction: float, progress: bool = False):
    """The wake ``name`` at ``fraction`` of its inflow speed, with its eddy viscosity kept (module docstring)."""
    from khalasi_flow_sim import make_flow

    cfg = weak_wake_config(name, fraction)
    return make_flow(name, inflow_speed=cfg.inflow_speed, reynolds=cfg.reynolds, progress=progress)


def build_flow(case: Case, ocean: Path | None = None, progress: bool = False):
    """The flow of a case, built as the paper run builds it (weak wakes by :func:`weak_wake`)."""
    from .evaluate import load_flow

    if case.inflow_fraction != 1.0:
        return weak_wake(case.flow, case.inflow_fraction, progress=progress)
    if case.flow in OCEAN_FILES:
        return load_flow(str((ocean_dir() if ocean is None else Path(ocean)) / case.flow))
    return load_flow(case.flow)


# ---- running episodes ----------------------------------------------------------------------------
_FLOWS: dict = {}
_CONTROLLERS: dict = {}


def run_chunk(case: Case, controller: str, first: int, n: int, ocean: str | None = None,
              env: dict | None = None, max_steps: int | None = None, tag: dict | None = None):
    """Episodes ``first .. first + n - 1`` of a case for one controller: (records, seconds).

    ``env`` overrides fields of the controller's env config (the robustness
    settings); ``tag`` is merged into every record.
    """
    from .evaluate import make_controller
    from .evaluation import evaluate_controller

    key = (case.flow, case.inflow_fraction)
    if key not in _FLOWS:
        if len(_FLOWS) >= 2:           # a wake is ~120 MB: keep this process's recent two
            _FLOWS.pop(next(iter(_FLOWS)))
        _FLOWS[key] = build_flow(case, ocean)
    if controller not in _CONTROLLERS:
        _CONTROLLERS[controller] = make_controller(controller)
    ctl, cfg = _CONTROLLERS[controller]
    cfg = apply_env(cfg, env)
    if max_steps is not None:
        cfg = replace(cfg, max_steps=int(max_steps))
    t0 = time.perf_counter()
    recs = evaluate_controller(ctl, _FLOWS[key], case.layout, n, seed=case.seed, config=cfg, first_episode=first)
    secs = time.perf_counter() - t0
    if hasattr(ctl, "replan_ms"):
        ctl.replan_ms.clear()
    for r in recs:
        r.pop("reward_terms", None)
        r.update(controller=controller, case=case.name, group=case.group, layout=case.layout, **(tag or {}))
    return recs, secs


def run_tasks(tasks, workers: int = 1, desc: str = "generalisation", store=None):
    """Run ``tasks`` (kwargs of :func:`run_chunk`); returns (records, {(case, controller): seconds}).

    With ``store`` (a :class:`~khalasi_policy.chunk_store.ChunkStore`) a chunk done before is read
    back instead of flown, and each new one is saved as it finishes (the run resumes).
    """
    from tqdm import tqdm

    from .evaluate import _init_worker

    records, seconds = [], {}
    bar = tqdm(total=sum(t["n"] for t in tasks), desc=desc, unit="ep", file=sys.stderr, dynamic_ncols=True)

    def collect(task, result, save=True):
        if store is not None and save:
            result = store.put(task, result)
        recs, secs = result
        records.extend(recs)
        k = (task["case"].name, task["controller"])
        seconds[k] = seconds.get(k, 0.0) + secs
        bar.update(task["n"])

    todo = []
    for t in tasks:
        done = store.get(t) if store is not None else None
        if done is None:
            todo.append(t)
        else:
            collect(t, done, save=False)        # read back, not saved again
    if store is not None and len(todo) < len(tasks):
        print(f"{desc}: {len(tasks) - len(todo)} of {len(tasks)} chunks read back from {store.path}",
              file=sys.stderr)
    if workers <= 1:
        _init_worker(quiet_flows=False)
        for t in todo:
            collect(t, run_chunk(**t))
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as pool:
            futs = {pool.submit(run_chunk, **t): t for t in todo}
            for fut in as_completed(futs):
                collect(futs[fut], fut.result())
    bar.close()
    records.sort(key=lambda r: (r["case"], r["controller"], str(r.get("setting", "")), r["episode_index"]))
    return records, seconds


def chunked(case: Case, controller: str, episodes: int, chunk: int, **kw) -> list[dict]:
    return [dict(case=case, controller=controller, first=f, n=min(chunk, episodes - f), **kw)
            for f in range(0, episodes, chunk)]


# ---- the report maths (pure) ----------------------------------------------------------------------
def _counts(recs) -> dict:
    out: dict = {}
    for r in recs:
        out[r["status"]] = out.get(r["status"], 0) + 1
    return dict(sorted(out.items()))


def impulse_ratios(recs, ref_recs) -> list[float]:
    """Per-episode ``impulse / reference impulse`` on the episodes both reached (by episode index)."""
    ref = {r["episode_index"]: r for r in ref_recs}
    out = []
    for r in recs:
        q = ref.get(r["episode_index"])
        if q is not None and r["success"] and q["success"] and q["thrust_impulse"] > 0:
            out.append(r["thrust_impulse"] / q["thrust_impulse"])
    return out


def ratio_stats(ratios) -> dict:
    return {"n": len(ratios), "mean": float(np.mean(ratios)) if ratios else float("nan"),
            "median": float(np.median(ratios)) if ratios else float("nan")}


def feasible_episodes(ref_recs) -> set[int]:
    """Episode indices the reference (full knowledge) reached from a valid spawn: the benchmark's feasible ones."""
    return {r["episode_index"] for r in ref_recs if r["success"] and r.get("spawn_valid", True)}


def case_summary(records, controllers, reference: str = REFERENCE) -> dict:
    """Summary of one case's records (all controllers): feasibility from ``reference``, then per controller.

    An episode is feasible iff the reference reached it from a valid spawn.
    Per controller: ``success_feasible`` (over the feasible episodes),
    ``success_all``, ``statuses_feasible`` / ``statuses_infeasible`` and the
    impulse ratio to the reference on the episodes both reached.
    """
    ref = [r for r in records if r["controller"] == reference]
    if not ref:
        raise ValueError(f"no {reference} records: feasibility is defined by {reference}")
    feasible = feasible_episodes(ref)
    out = {"episodes": len(ref), "feasible": len(feasible), "infeasible": len(ref) - len(feasible),
           "controllers": {}}
    for c in controllers:
        rs = [r for r in records if r["controller"] == c]
        fe = [r for r in rs if r["episode_index"] in feasible]
        inf = [r for r in rs if r["episode_index"] not in feasible]
        out["controllers"][c] = {
            "episodes": len(rs),
            "success_feasible": float(np.mean([r["success"] for r in fe])) if fe else float("nan"),
            "success_all": float(np.mean([r["success"] for r in rs])) if rs else float("nan"),
            "statuses_feasible": _counts(fe), "statuses_infeasible": _counts(inf),
            "impulse_vs_reference": ratio_stats(impulse_ratios(rs, ref)),
        }
    return out


def summarise(records, cases, controllers, reference: str = REFERENCE) -> dict:
    """{case name: :func:`case_summary`} for the cases that have records."""
    return {c.name: case_summary([r for r in records if r["case"] == c.name], controllers, reference)
            for c in cases if any(r["case"] == c.name for r in records)}


def cost_summary(seconds: dict, records, cases_full: int, episodes_full: int, workers: int) -> dict:
    """Seconds per episode per controller (this run) and the projected wall time of the full benchmark."""
    per: dict = {}
    for (case, ctl), s in seconds.items():
        n = sum(1 for r in records if r["case"] == case and r["controller"] == ctl)
        tot = per.setdefault(ctl, [0.0, 0])
        tot[0] += s
        tot[1] += n
    s_per_ep = {c: s / n for c, (s, n) in per.items() if n}
    projected = sum(s_per_ep.values()) * cases_full * episodes_full / max(workers, 1)
    return {"seconds_per_episode": s_per_ep, "projected_full_wall_s": projected, "full_cases": cases_full,
            "full_episodes_per_case": episodes_full, "workers": workers}


# ---- outputs ---------------------------------------------------------------------------------------
def _pct(x) -> str:
    return "–" if not np.isfinite(x) else f"{100 * x:.0f} %"


def _ratio(st) -> str:
    return "–" if not st["n"] else f"{st['mean']:.2f} / {st['median']:.2f} (n={st['n']})"


def _statuses(d) -> str:
    return ", ".join(f"{k} {v}" for k, v in d.items()) or "–"


def benchmark_markdown(summary, cases, skipped, controllers, labels, meta, cost) -> str:
    quick = meta["quick"]
    head = ("# Generalisation benchmark: **quick pipeline run, not the benchmark**" if quick
            else "# Generalisation benchmark")
    md = [head, "",
          f"`{meta['command']}`: {meta['episodes']} episodes per case"
          + (f", at most {meta['max_steps']} steps each" if meta["max_steps"] else "")
          + f", each case with its own fixed seed (base {meta['seed']}); every controller flies the same "
          "episodes.  Feasible: A* (full knowledge of the true flow) reached the goal; the other episodes are "
          "reported apart.  Definitions and the weak wakes' physics: `khalasi_policy.generalisation`.", "",
          "## Success (over feasible episodes; over all in brackets)", "",
          "| case | feasible | " + " | ".join(labels[c] for c in controllers) + " |",
          "|---|---:|" + "---:|" * len(controllers)]
    by_name = {c.name: c for c in cases}
    for name, s in summary.items():
        cells = [f"{_pct(s['controllers'][c]['success_feasible'])} ({_pct(s['controllers'][c]['success_all'])})"
                 for c in controllers]
        md.append(f"| {name} ({by_name[name].group}) | {s['feasible']}/{s['episodes']} | " + " | ".join(cells) + " |")
    for name, why in skipped:
        md.append(f"| {name} | skipped: {why} |" + " |" * len(controllers))
    others = [c for c in controllers if c != REFERENCE]
    md += ["", "## Thrust impulse / A*'s on the episodes both reached (mean / median of per-episode ratios)", "",
           "| case | " + " | ".join(labels[c] for c in others) + " |", "|---|" + "---:|" * len(others)]
    for name, s in summary.items():
        md.append(f"| {name} | " + " | ".join(_ratio(s["controllers"][c]["impulse_vs_reference"]) for c in others)
                  + " |")
    md += ["", "## Failure causes (status counts: feasible episodes; infeasible ones)", "",
           "| case | controller | feasible | infeasible |", "|---|---|---|---|"]
    for name, s in summary.items():
        for c in controllers:
            d = s["controllers"][c]
            md.append(f"| {name} | {labels[c]} | {_statuses(d['statuses_feasible'])} | "
                      f"{_statuses(d['statuses_infeasible'])} |")
    md += ["", "![success per case](generalisation.png)", "", "## Cost of this run", "",
           "| controller | s per episode |", "|---|---:|"]
    md += [f"| {labels.get(c, c)} | {v:.2f} |" for c, v in cost["seconds_per_episode"].items()]
    md += ["", f"Measured on {os.cpu_count()} CPUs (load average at the end {os.getloadavg()[0]:.1f}), "
           f"{cost['workers']} worker processes, {meta['wall_s']:.0f} s wall"
           + (f" ({meta['chunks_reused']} of {meta['chunks']} chunks read back from `chunks.jsonl`; their seconds "
              "are those measured when they ran)" if meta.get("chunks_reused") else "")
           + ".  Projected wall time of the full "
           f"benchmark ({cost['full_cases']} cases x {cost['full_episodes_per_case']} episodes x these "
           f"controllers, {cost['workers']} workers, this load): {cost['projected_full_wall_s'] / 3600:.1f} h."
           + (" Quick-run episodes are shorter (step limit), so the projection is a lower bound." if quick else "")]
    return "\n".join(md) + "\n"


def benchmark_figure(path: Path, summary, controllers, labels, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    k = len(controllers)
    w = 0.8 / max(k, 1)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(8.0, 0.75 * len(names) + 3), 4.6), layout="constrained")
    for j, c in enumerate(controllers):
        fe = [summary[n]["controllers"][c]["success_feasible"] for n in names]
        al = [summary[n]["controllers"][c]["success_all"] for n in names]
        xs = x - 0.4 + w * (j + 0.5)
        ax.bar(xs, np.nan_to_num(fe), w, label=labels[c])
        ax.plot(xs, al, "k.", ms=4)
    ax.axhline(0.95, color="0.4", lw=0.8, ls="--", label="95 % (issue 17's target)")
    ax.set_xticks(x, names, rotation=40, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success (bars: feasible episodes; dots: all)")
    ax.set_title(title, fontsize=10)
    fig.legend(fontsize=8, ncols=k + 1, loc="outside upper center")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def label_of(spec: str) -> str:
    return Path(spec).stem if spec.endswith(".pt") else spec


# ---- robustness ----------------------------------------------------------------------------------
def robustness_settings() -> list[tuple[str, float]]:
    """(kind, level) with the shared clean setting once: ("clean", 0), then noise, dropout and noise with the
    GPR told the sensor's noise (``noise_gpr``: its ``noise_std`` set to the level, as a user would) > 0."""
    return ([("clean", 0.0)] + [("noise", v) for v in NOISE_LEVELS if v > 0]
            + [("dropout", p) for p in DROPOUT_LEVELS if p > 0]
            + [("noise_gpr", v) for v in NOISE_LEVELS if v > 0])


def setting_env(kind: str, level: float) -> dict:
    """Env overrides of a setting; ``gpr_noise_std`` sets both components of the GPR's ``noise_std``."""
    return {"noise": {"sensor_noise": level}, "dropout": {"sensor_dropout": level},
            "noise_gpr": {"sensor_noise": level, "gpr_noise_std": level}}.get(kind, {})


def apply_env(cfg, env: dict | None):
    """``cfg`` with a setting's overrides (:func:`setting_env`) applied."""
    env = dict(env or {})
    g = env.pop("gpr_noise_std", None)
    cfg = replace(cfg, **env)
    if g is not None:
        cfg = replace(cfg, gpr=replace(cfg.gpr, noise_std=(float(g), float(g))))
    return cfg


def setting_name(kind: str, level: float) -> str:
    return "clean" if kind == "clean" else f"{kind}={level:g}"


def robustness_summary(records, policies) -> dict:
    """{policy: {setting: success, impulse mean/std of successes, ratio to the clean run (both reached)}}."""
    out = {}
    for p in policies:
        rs = [r for r in records if r["controller"] == p]
        clean = [r for r in rs if r["setting"] == "clean"]
        out[p] = {}
        for kind, level in robustness_settings():
            s = setting_name(kind, level)
            cur = [r for r in rs if r["setting"] == s]
            if not cur:
                continue
            imp = [r["thrust_impulse"] for r in cur if r["success"]]
            out[p][s] = {"kind": kind, "level": level, "episodes": len(cur),
                         "success": float(np.mean([r["success"] for r in cur])),
                         "impulse_mean": float(np.mean(imp)) if imp else float("nan"),
                         "impulse_std": float(np.std(imp)) if imp else float("nan"),
                         "statuses": _counts(cur),
                         "impulse_vs_clean": ratio_stats(impulse_ratios(cur, clean))}
    return out


def robustness_figure(path: Path, summary, labels, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(9, 6), layout="constrained", sharex="col")
    for col, (kind, levels, unit) in enumerate((("noise", NOISE_LEVELS, "sensor noise std [m/s]"),
                                                ("dropout", DROPOUT_LEVELS, "sensor dropout probability"))):
        for p, by in summary.items():
            for k, style, note in ((kind, "o-", ""), ("noise_gpr", "s--", " (GPR noise_std = sensor's)")):
                if k == "noise_gpr" and kind != "noise":
                    continue
                pts = [(lv, by.get(setting_name(k if lv > 0 else "clean", lv))) for lv in levels]
                pts = [(lv, s) for lv, s in pts if s is not None]
                if len(pts) < 2:
                    continue
                xs = [lv for lv, _ in pts]
                axes[0, col].plot(xs, [s["success"] for _, s in pts], style, label=labels.get(p, p) + note)
                axes[1, col].errorbar(xs, [s["impulse_mean"] for _, s in pts],
                                      yerr=[s["impulse_std"] for _, s in pts], fmt=style, capsize=3,
                                      label=labels.get(p, p) + note)
        axes[0, col].set_ylim(0, 1.05)
        axes[0, col].set_ylabel("success")
        axes[1, col].set_ylabel("thrust impulse of successes [N s]")
        axes[1, col].set_xlabel(unit)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def robustness_markdown(summary, labels, meta) -> str:
    head = ("# Robustness to sensor noise and dropout: **quick pipeline run, not the measurement**"
            if meta["quick"] else "# Robustness to sensor noise and dropout")
    md = [head, "", f"`{meta['command']}`: single cylinder, vertical layout, the same {meta['episodes']} episodes "
          f"(seed {meta['seed']}) at every setting" + (f", at most {meta['max_steps']} steps" if meta["max_steps"]
                                                        else "") + ". Impulse ratio: per episode against the same "
          "policy's clean run, on the episodes both reached (mean / median).", "",
          "| policy | setting | success | impulse (N s, successes) | impulse / clean | statuses |",
          "|---|---|---:|---:|---:|---|"]
    for p, by in summary.items():
        for s, d in by.items():
            imp = "–" if not np.isfinite(d["impulse_mean"]) else f"{d['impulse_mean']:.0f} ± {d['impulse_std']:.0f}"
            md.append(f"| {labels.get(p, p)} | {s} | {_pct(d['success'])} | {imp} | {_ratio(d['impulse_vs_clean'])} "
                      f"| {_statuses(d['statuses'])} |")
    md += ["", "![robustness](robustness.png)", "", f"{meta['wall_s']:.0f} s wall, {meta['workers']} workers."]
    return "\n".join(md) + "\n"


# ---- entry points ----------------------------------------------------------------------------------
def run_benchmark(policies, out: Path, episodes: int = EPISODES, workers: int = 1, seed: int = BENCHMARK_SEED,
                  case_names=None, chunk: int = 10, max_steps: int | None = None, quick: bool = False,
                  command: str = "python -m khalasi_policy.generalisation", ocean: Path | None = None) -> dict:
    """The benchmark into ``out`` (module docstring); returns the summary blob."""
    controllers = list(dict.fromkeys([*policies, *BASELINES]))
    labels = {c: label_of(c) for c in controllers}
    ocean = ocean_dir() if ocean is None else Path(ocean)
    cases, skipped = benchmark_cases(case_names, seed, ocean)
    ok = []
    for c in cases:        # build (and cache) every flow here once, so workers only load
        try:
            build_flow(c, ocean, progress=True)
            ok.append(c)
        except Exception as e:  # noqa: BLE001 - a flow that fails to load skips its case, with the reason
            skipped.append((c.name, f"{type(e).__name__}: {e}"))
    tasks = []
    for c in ok:           # A* first: the slowest chunks start first
        for ctl in sorted(controllers, key=lambda s: s != REFERENCE):
            tasks += chunked(c, ctl, episodes, chunk, max_steps=max_steps, ocean=str(ocean))
    store = ChunkStore(out / "chunks.jsonl")
    t0 = time.perf_counter()
    records, seconds = run_tasks(tasks, workers, desc="generalisation", store=store)
    wall = time.perf_counter() - t0
    summary = summarise(records, ok, controllers)
    cost = cost_summary(seconds, records, len(CASE_TABLE), EPISODES, workers)
    meta = {"command": command, "episodes": episodes, "seed": seed, "max_steps": max_steps, "quick": quick,
            "workers": workers, "wall_s": wall, "controllers": controllers, "chunks": len(tasks),
            "chunks_reused": store.hits}
    out.mkdir(parents=True, exist_ok=True)
    (out / "generalisation.md").write_text(benchmark_markdown(summary, ok, skipped, controllers, labels, meta, cost))
    benchmark_figure(out / "generalisation.png", summary, controllers, labels,
                     ("QUICK PIPELINE RUN - " if quick else "") + f"success per case, {episodes} episodes each")
    blob = {"meta": meta, "cases": [asdict(c) for c in ok], "skipped": skipped, "summary": summary, "cost": cost,
            "seconds": {f"{k[0]}|{k[1]}": v for k, v in seconds.items()}, "records": records}
    (out / "generalisation_records.json").write_text(json.dumps(blob, indent=1, default=float))
    return blob


def run_robustness(policies, out: Path, episodes: int = EPISODES, workers: int = 1, seed: int = ROBUSTNESS_SEED,
                   chunk: int = 10, max_steps: int | None = None, quick: bool = False,
                   command: str = "python -m khalasi_policy.generalisation --part robustness") -> dict:
    """The robustness curves into ``out`` (module docstring); returns the summary blob."""
    case = Case("single_cylinder/vertical", "robustness", "single_cylinder", "vertical", seed)
    labels = {p: label_of(p) for p in policies}
    tasks = []
    for p in policies:
        for kind, level in robustness_settings():
            tasks += chunked(case, p, episodes, chunk, env=setting_env(kind, level), max_steps=max_steps,
                             tag={"setting": setting_name(kind, level)})
    t0 = time.perf_counter()
    records, seconds = run_tasks(tasks, workers, desc="robustness", store=ChunkStore(out / "robustness_chunks.jsonl"))
    wall = time.perf_counter() - t0
    summary = robustness_summary(records, policies)
    meta = {"command": command, "episodes": episodes, "seed": seed, "max_steps": max_steps, "quick": quick,
            "workers": workers, "wall_s": wall}
    out.mkdir(parents=True, exist_ok=True)
    (out / "robustness.md").write_text(robustness_markdown(summary, labels, meta))
    robustness_figure(out / "robustness.png", summary, labels,
                      ("QUICK PIPELINE RUN - " if quick else "") + f"single cylinder, vertical, {episodes} episodes")
    blob = {"meta": meta, "summary": summary, "records": records}
    (out / "robustness.json").write_text(json.dumps(blob, indent=1, default=float))
    return blob


def run_for_paper(policy: str, out: Path, repo: Path, episodes: int, workers: int, quick: bool) -> None:
    """``scripts/paper.py --generalisation``: the benchmark and the robustness curves next to ``paper.md``."""
    max_steps = QUICK["max_steps"] if quick else None
    cmd = "scripts/paper.py --generalisation" + (" --quick" if quick else "")
    run_benchmark([policy], out, episodes, workers, max_steps=max_steps, quick=quick, command=cmd,
                  ocean=ocean_dir(repo))
    run_robustness([policy], out, episodes, workers, max_steps=max_steps, quick=quick, command=cmd)
    print(f"wrote {out}/generalisation.md and robustness.md", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    from khalasi_msgs_py.cli import CliParser  # one-line usage errors, exit 2

    ap = CliParser(prog="python -m khalasi_policy.generalisation", description=__doc__.split("\n")[0])
    ap.add_argument("--policy", action="append", default=None,
                    help="a shipped policy name or a policy file (repeatable; default khalasi)")
    ap.add_argument("--part", choices=("benchmark", "robustness", "both"), default="benchmark")
    ap.add_argument("--episodes", type=int, default=EPISODES, help="episodes per case (and robustness setting)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=10, help="episodes per worker task, stepped together")
    ap.add_argument("--seed", type=int, default=None,
                    help=f"base seed (default {BENCHMARK_SEED} benchmark, {ROBUSTNESS_SEED} robustness)")
    ap.add_argument("--cases", nargs="+", default=None, help="a subset of the cases (default all)")
    ap.add_argument("--max-steps", type=int, default=None, help="override the step limit (a shorter test)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default results, or results/quick)")
    ap.add_argument("--quick", action="store_true",
                    help=f"{QUICK['episodes']} episodes of at most {QUICK['max_steps']} steps (a pipeline test)")
    ap.add_argument("--list", action="store_true", help="print the cases and exit")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.list:
        for c in CASE_TABLE:
            print(f"{c.name:40s} {c.group:14s} seed {c.seed}")
        return 0
    if a.episodes < 1 or a.workers < 1 or a.chunk < 1 or (a.max_steps is not None and a.max_steps < 1):
        ap.error("--episodes, --workers, --chunk and --max-steps must be >= 1")
    if a.episodes > CASE_SEED_STRIDE:
        ap.error(f"--episodes must be <= {CASE_SEED_STRIDE} (each case owns {CASE_SEED_STRIDE} seeds)")
    policies = a.policy or ["khalasi"]
    episodes = QUICK["episodes"] if a.quick else a.episodes
    max_steps = a.max_steps if a.max_steps is not None else (QUICK["max_steps"] if a.quick else None)
    out = a.out or Path("results") / ("quick" if a.quick else "")
    from .evaluate import make_controller
    from .policy import PolicyLoadError
    try:           # fail early, before any folder or episode, on unknown names or bad files
        for p in policies:
            make_controller(p)
        if a.part != "robustness":
            benchmark_cases(a.cases)
    except (PolicyLoadError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    import torch
    torch.set_num_threads(1)
    command = "python -m khalasi_policy.generalisation " + " ".join(argv if argv is not None else sys.argv[1:])
    if a.part in ("benchmark", "both"):
        blob = run_benchmark(policies, out, episodes, a.workers, BENCHMARK_SEED if a.seed is None else a.seed,
                             a.cases, a.chunk, max_steps, a.quick, command.strip())
        print((out / "generalisation.md").read_text())
        print(f"wrote {out}/generalisation.md, generalisation.png, generalisation_records.json "
              f"in {blob['meta']['wall_s']:.0f} s", file=sys.stderr)
    if a.part in ("robustness", "both"):
        blob = run_robustness(policies, out, episodes, a.workers, ROBUSTNESS_SEED if a.seed is None else a.seed,
                              a.chunk, max_steps, a.quick, command.strip())
        print((out / "robustness.md").read_text())
        print(f"wrote {out}/robustness.md, robustness.png, robustness.json in {blob['meta']['wall_s']:.0f} s",
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
