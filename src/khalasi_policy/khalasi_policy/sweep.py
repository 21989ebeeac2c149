"""Multi-seed training sweeps: one run per seed, held-out selection over every snapshot, a summary across seeds.

    python -m khalasi_policy.sweep --config src/khalasi_policy/khalasi_policy/configs/khalasi.yaml \\
        --seeds 0 1 2 3 --out runs/sweep-khalasi [--set train.total_env_steps=60000 ...] \\
        --backend ray [--address auto]

1. Training: one :func:`khalasi_policy.train.train` run per seed in
   ``OUT/seed_<s>/`` (the config's ``seed`` = s, one torch thread,
   ``train.keep_eval_snapshots`` on), each its own process (``--backend local``,
   ``--workers`` at a time) or a 1-CPU Ray task; its output goes to
   ``OUT/seed_<s>/train.log``.  Running the same command again resumes
   unfinished runs from their ``checkpoint.pt`` (as ``train --resume``) and
   skips finished ones; a sweep folder holds one configuration (another
   config or ``--set`` is refused), more seeds may be added.
2. Selection: every run's ``snapshots/policy_*.pt`` against A* on the
   held-out episodes of :mod:`khalasi_policy.selection` (seed 0 episodes
   20-49, vertical, each of the config's flows); the rule picks one
   snapshot per run and one for the sweep (``OUT/selected.json``: how a
   shipped policy is chosen).
3. Summary: each run's selected and last snapshot are scored on a disjoint
   set (seed 0 episodes 50-79: the selected one's selection scores are
   optimistic); success (mean over flows) and energy (mean thrust impulse of
   the successful episodes, mean over flows) across seeds as mean and
   interquartile mean with 95 % percentile-bootstrap intervals over seeds
   (rliable's aggregates; scipy's bootstrap, seeded), in ``OUT/summary.md``,
   ``summary.json`` and ``summary.png``.

``--backend ray`` needs the extra (``pip install -e '.[ray]'``) and, on a
cluster, ``OUT``, the config's ``init_from`` files and ``$KHALASI_CACHE`` on
a file system every node shares (see :mod:`khalasi_policy.backends`).
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from contextlib import nullcontext, redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import yaml

from .backends import BackendError, check_backend, ray_map, ray_session
from .selection import pick, select

SCORE_FIRST, SCORE_EPISODES = 50, 30
CONFIG_KEYS = ("name", "flows", "env", "sac", "train")


class SweepError(ValueError):
    """A sweep that cannot start as asked (bad --set, another sweep in OUT, no snapshots)."""


# ---- configuration ----------------------------------------------------------------------------
def apply_overrides(cfg: dict, overrides) -> dict:
    """``cfg`` with each ``"a.b.c=value"`` set (value parsed as YAML); a copy."""
    cfg = json.loads(json.dumps(cfg))
    for item in overrides:
        key, sep, text = item.partition("=")
        parts = key.strip().split(".")
        if not sep or not all(parts):
            raise SweepError(f"--set {item!r}: expected key=value, e.g. train.total_env_steps=60000")
        if parts[0] not in CONFIG_KEYS:
            raise SweepError(f"--set {item!r}: {parts[0]!r} is not a config section ({', '.join(CONFIG_KEYS)}); "
                             "seeds come from --seeds")
        node = cfg
        for p in parts[:-1]:
            if not isinstance(node.get(p), dict):
                raise SweepError(f"--set {item!r}: {p!r} is not a section of the config")
            node = node[p]
        node[parts[-1]] = yaml.safe_load(text)
    return cfg


def run_config(cfg: dict, seed: int) -> dict:
    """The config of one seed's run: its seed, one thread, every evaluated snapshot kept."""
    from .train import DEFAULT_TRAIN
    run = json.loads(json.dumps(cfg))
    run["seed"] = int(seed)
    run["train"] = {**DEFAULT_TRAIN, **run["train"], "threads": 1, "keep_eval_snapshots": True}
    return run


def check_sweep_folder(out: Path, cfg: dict, write: bool = True) -> None:
    """Refuse a folder holding another sweep; record this one's configuration in ``OUT/sweep.yaml``."""
    path = out / "sweep.yaml"
    if path.exists():
        old = yaml.safe_load(path.read_text())
        if old.get("config") != cfg:
            raise SweepError(f"{out} holds a sweep with another configuration ({path}); choose another --out")
        return
    if not write:
        return
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({"config": cfg}, sort_keys=False))


# ---- training (worker side) -------------------------------------------------------------------
def checkpoint_steps(out: Path) -> int:
    """Env steps in a run folder's ``checkpoint.pt`` (0 when there is none)."""
    import torch
    ckpt = Path(out) / "checkpoint.pt"
    return int(torch.load(ckpt, weights_only=True)["env_steps"]) if ckpt.exists() else 0


def train_one(cfg: dict, out: str, command: str) -> dict:
    """One seed's run in ``out`` (resumed from its checkpoint; skipped when finished); output to train.log."""
    from .train import train

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    before = checkpoint_steps(out)
    t0 = time.perf_counter()
    if before < int(cfg["train"]["total_env_steps"]):
        from threadpoolctl import threadpool_limits
        # one thread for BLAS and OpenMP too (train pins torch's), so runs side by side do not oversubscribe
        with open(out / "train.log", "a") as log, redirect_stdout(log), redirect_stderr(log), threadpool_limits(1):
            train(cfg, out, resume=(out / "checkpoint.pt").exists(), command=command)
    return {"seed": cfg["seed"], "out": str(out), "resumed_from": before, "env_steps": checkpoint_steps(out),
            "wall_s": time.perf_counter() - t0}


def train_all(configs: dict, out: Path, command: str, backend: str, workers: int, address=None, log=print):
    """Run every seed's training; returns {seed: train_one's dict}."""
    calls = [((cfg, str(out / f"seed_{s}"), f"{command}  # seed {s}"), {}) for s, cfg in configs.items()]
    seeds = list(configs)
    done = {}

    def report(i, res):
        done[seeds[i]] = res
        log(f"seed {seeds[i]}: {res['env_steps']} env steps (from {res['resumed_from']}) in {res['wall_s']:.0f} s"
            f" -> {res['out']}")

    if backend == "ray":
        for i, res in ray_map(train_one, calls, address=address, cpus_per_task=1):
            report(i, res)
    elif workers <= 1:
        for i, (a, k) in enumerate(calls):
            report(i, train_one(*a, **k))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed
        # spawn: a forked child would inherit this process's torch thread pools
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futs = {pool.submit(train_one, *a, **k): i for i, (a, k) in enumerate(calls)}
            for fut in as_completed(futs):
                report(futs[fut], fut.result())
    return done


# ---- statistics across seeds ------------------------------------------------------------------
def iqm(x, axis=-1):
    """Interquartile mean (the mean of the middle 50 %; rliable's aggregate)."""
    from scipy.stats import trim_mean
    return trim_mean(x, 0.25, axis=axis)


def aggregate(values, seed: int = 0, n_resamples: int = 2000, confidence: float = 0.95) -> dict:
    """Mean and IQM of the finite ``values`` with percentile-bootstrap intervals over them."""
    from scipy.stats import bootstrap

    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    out = {"n": int(v.size)}
    for name, fn in (("mean", lambda x, axis=-1: np.mean(x, axis=axis)), ("iqm", iqm)):
        if v.size == 0:
            out[name], out[f"{name}_ci"] = float("nan"), [float("nan"), float("nan")]
            continue
        est = float(fn(v))
        if v.size < 2 or np.ptp(v) == 0:   # one value (or all equal): the interval is that value
            ci = [est, est]
        else:
            res = bootstrap((v,), fn, n_resamples=n_resamples, confidence_level=confidence, method="percentile",
                            vectorized=True, rng=np.random.default_rng(seed))
            ci = [float(res.confidence_interval.low), float(res.confidence_interval.high)]
        out[name], out[f"{name}_ci"] = est, ci
    return out


# ---- the sweep --------------------------------------------------------------------------------
def snapshots_of(run: Path) -> list[Path]:
    snaps = sorted((Path(run) / "snapshots").glob("policy_*.pt"))
    if not snaps:
        raise SweepError(f"{run}: no snapshots (train.total_env_steps < train.eval_every?)")
    return snaps


def snapshot_steps(path) -> int:
    return int(Path(path).stem.split("_")[-1])


def run_sweep(cfg: dict, seeds, out: Path, backend: str = "local", workers: int = 2, address: str | None = None,
              command: str = "", select_kw: dict | None = None, score_first: int = SCORE_FIRST,
              score_episodes: int = SCORE_EPISODES, log=print) -> dict:
    """Train, select and summarise (see module docstring); returns the summary dict."""
    select_kw = dict(select_kw or {})
    out = Path(out).resolve()       # Ray workers need paths that do not depend on their working directory
    check_sweep_folder(out, cfg)
    configs = {int(s): run_config(cfg, s) for s in seeds}
    flows = tuple(cfg["flows"])
    session = ray_session(address, workers if workers > 1 else None) if backend == "ray" else nullcontext()
    with session:
        trained = train_all(configs, out, command, backend, workers, address, log)
        runs = {s: snapshots_of(out / f"seed_{s}") for s in configs}
        every = [str(p) for s in configs for p in runs[s]]
        ev = dict(workers=workers, backend=backend, address=address, flows=flows,
                  max_steps=select_kw.pop("max_steps", None))
        log(f"selection: {len(every)} snapshots x {len(flows)} flows on held-out episodes")
        sel = select(every, **ev, **select_kw)
        per_run_best = {s: pick({str(p): sel["results"][str(p)] for p in runs[s]}) for s in configs}
        scored = sorted({per_run_best[s] for s in configs} | {str(runs[s][-1]) for s in configs})
        log(f"scoring: {len(scored)} policies on episodes {score_first}-{score_first + score_episodes - 1}")
        score = select(scored, seed=sel["seed"], first_episode=score_first, episodes=score_episodes, **ev)
    summary = summarise(configs, trained, runs, sel, per_run_best, score)
    write_summary(out, summary, sel, score)
    return summary


def summarise(configs, trained, runs, sel, per_run_best, score) -> dict:
    seeds = {}
    for s in configs:
        best, last = per_run_best[s], str(runs[s][-1])
        seeds[s] = {"env_steps": trained[s]["env_steps"], "snapshots": len(runs[s]), "selected": best,
                    "selection": {k: sel["results"][best][k] for k in ("success", "energy", "energy_ratio",
                                                                      "min_success", "meets_target")},
                    "curve": [{"env_steps": snapshot_steps(p), **{k: sel["results"][str(p)][k] for k in
                                                                  ("success", "energy", "energy_ratio")}}
                              for p in runs[s]],
                    "score_selected": {k: score["results"][best][k] for k in ("success", "energy", "energy_ratio")},
                    "score_last": {k: score["results"][last][k] for k in ("success", "energy", "energy_ratio")}}
    agg = {}
    for which in ("score_selected", "score_last"):
        agg[which] = {m: aggregate([seeds[s][which][m] for s in seeds]) for m in ("success", "energy", "energy_ratio")}
    return {"seeds": seeds, "aggregate": agg, "selected": sel["best"],
            "selected_result": sel["results"][sel["best"]], "selection_episodes": sel["episodes"],
            "score_episodes": score["episodes"], "flows": sel["flows"], "astar_from": sel["astar_from"]}


def _ci(a: dict, key: str, scale: float = 1.0, digits: int = 1) -> str:
    if not np.isfinite(a[key]):
        return "n/a"
    lo, hi = a[f"{key}_ci"]
    return f"{scale * a[key]:.{digits}f} [{scale * lo:.{digits}f}, {scale * hi:.{digits}f}]"


def summary_markdown(summary: dict) -> str:
    sel_eps, sc_eps = summary["selection_episodes"], summary["score_episodes"]
    lines = [f"# Sweep over seeds {', '.join(str(s) for s in summary['seeds'])}", "",
             f"Flows {', '.join(summary['flows'])}; vertical layout; episodes of seed 0. Selection on episodes "
             f"{sel_eps[0]}-{sel_eps[-1]} (A* from {summary['astar_from']}), scores on the disjoint "
             f"{sc_eps[0]}-{sc_eps[-1]}. Success is the mean over flows; energy the mean thrust impulse (N s) of "
             "the successful episodes, mean over flows; ratio = energy / A*'s.", "",
             "| seed | env steps | snapshots | selected | selection success | selection ratio | "
             "score success (selected) | energy (selected) | score success (last) | energy (last) |",
             "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|"]

    def e(x):
        return "n/a" if not np.isfinite(x) else f"{x:.0f}"
    for s, r in summary["seeds"].items():
        lines.append(f"| {s} | {r['env_steps']} | {r['snapshots']} | {Path(r['selected']).name} | "
                     f"{100 * r['selection']['success']:.1f} % | {r['selection']['energy_ratio']:.2f} | "
                     f"{100 * r['score_selected']['success']:.1f} % | {e(r['score_selected']['energy'])} | "
                     f"{100 * r['score_last']['success']:.1f} % | {e(r['score_last']['energy'])} |")
    lines += ["", "Across seeds (95 % percentile-bootstrap intervals over seeds):", "",
              "| policy of each run | metric | mean [CI] | IQM [CI] | seeds |", "|---|---|---:|---:|---:|"]
    for which, label in (("score_selected", "selected snapshot"), ("score_last", "last snapshot")):
        a = summary["aggregate"][which]
        lines.append(f"| {label} | success (%) | {_ci(a['success'], 'mean', 100)} | {_ci(a['success'], 'iqm', 100)} | "
                     f"{a['success']['n']} |")
        lines.append(f"| {label} | energy (N s) | {_ci(a['energy'], 'mean', digits=0)} | "
                     f"{_ci(a['energy'], 'iqm', digits=0)} | {a['energy']['n']} |")
        lines.append(f"| {label} | energy / A* | {_ci(a['energy_ratio'], 'mean', digits=2)} | "
                     f"{_ci(a['energy_ratio'], 'iqm', digits=2)} | {a['energy_ratio']['n']} |")
    r = summary["selected_result"]
    lines += ["", f"Selected for the sweep: `{summary['selected']}` (selection success {100 * r['success']:.1f} %, "
              f"worst flow {100 * r['min_success']:.1f} %, {r['energy_ratio']:.2f} x A*, "
              f"target {'met' if r['meets_target'] else 'not met'}).", ""]
    return "\n".join(lines)


def plot_summary(summary: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(10, 7))
    for s, r in summary["seeds"].items():
        steps = [c["env_steps"] for c in r["curve"]]
        line, = ax[0, 0].plot(steps, [100 * c["success"] for c in r["curve"]], "o-", label=f"seed {s}")
        ax[0, 1].plot(steps, [c["energy_ratio"] for c in r["curve"]], "o-", color=line.get_color())
        k = snapshot_steps(r["selected"])
        ax[0, 0].plot([k], [100 * r["selection"]["success"]], "*", ms=14, color=line.get_color())
    ax[0, 0].set(xlabel="env steps", ylabel="held-out success (%)", title="snapshots (star: selected)")
    ax[0, 1].set(xlabel="env steps", ylabel="energy / A*", title="snapshots on the selection episodes")
    ax[0, 0].legend(fontsize=8)
    for col, (metric, scale, label) in enumerate((("success", 100, "success (%)"), ("energy", 1, "energy (N s)"))):
        a = ax[1, col]
        for j, which in enumerate(("score_selected", "score_last")):
            agg = summary["aggregate"][which][metric]
            for k, stat in enumerate(("mean", "iqm")):
                y = scale * agg[stat]
                if not np.isfinite(y):
                    continue
                lo, hi = (scale * v for v in agg[f"{stat}_ci"])
                a.errorbar([2 * j + k], [y], yerr=[[y - lo], [hi - y]], fmt="o", capsize=4)
            pts = [scale * r[which][metric] for r in summary["seeds"].values()]
            a.plot([2 * j + 0.5] * len(pts), pts, "k.", alpha=0.5)
        a.set_xticks([0, 1, 2, 3], ["selected\nmean", "selected\nIQM", "last\nmean", "last\nIQM"])
        a.set(ylabel=label, title="scored across seeds: 95 % bootstrap CI, dots = seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_summary(out: Path, summary: dict, sel: dict, score: dict) -> None:
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    (out / "summary.md").write_text(summary_markdown(summary))
    (out / "selected.json").write_text(json.dumps({"selected": sel["best"], "result": sel["results"][sel["best"]],
                                                   "episodes": sel["episodes"], "flows": sel["flows"]}, indent=1))
    (out / "selection_records.json").write_text(json.dumps({k: sel[k] for k in ("seed", "episodes", "results",
                                                                                "records")}))
    (out / "score_records.json").write_text(json.dumps({k: score[k] for k in ("seed", "episodes", "results",
                                                                              "records")}))
    plot_summary(summary, out / "summary.png")


def main(argv=None) -> int:
    from .selection import SELECTION_EPISODES, SELECTION_FIRST
    from .evaluate import check_comparable
    from .train import env_config_from, load_config, sac_config_from

    from khalasi_msgs_py.cli import CliParser  # one-line usage errors, exit 2

    ap = CliParser(prog="python -m khalasi_policy.sweep", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", required=True, type=Path)
    ap.add_argument("--seeds", required=True, type=int, nargs="+")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a config entry, e.g. train.total_env_steps=60000 (repeatable)")
    ap.add_argument("--out", type=Path, default=None, help="sweep folder (default runs/sweep-<name>)")
    ap.add_argument("--backend", choices=("local", "ray"), default="local")
    ap.add_argument("--address", default=None, help="with --backend ray: the cluster to join (auto, ray://...)")
    ap.add_argument("--workers", type=int, default=2,
                    help="local: training runs / evaluation processes at a time; ray: a local Ray's CPUs")
    ap.add_argument("--select-first", type=int, default=SELECTION_FIRST)
    ap.add_argument("--select-episodes", type=int, default=SELECTION_EPISODES)
    ap.add_argument("--score-first", type=int, default=SCORE_FIRST)
    ap.add_argument("--score-episodes", type=int, default=SCORE_EPISODES)
    ap.add_argument("--astar-records", type=Path, default=Path("results/paper_records.json"),
                    help="records JSON holding A* on the selection episodes (else A* is evaluated)")
    ap.add_argument("--eval-max-steps", type=int, default=None,
                    help="step limit of selection and scoring episodes (default the paper's 1500; smoke tests)")
    a = ap.parse_args(argv)
    if len(set(a.seeds)) != len(a.seeds) or min(a.seeds) < 0:
        ap.error("--seeds must be distinct and >= 0")
    if min(a.workers, a.select_episodes, a.score_episodes) < 1 or min(a.select_first, a.score_first) < 0:
        ap.error("--workers and the episode counts must be >= 1, first episodes >= 0")
    sel_range = range(a.select_first, a.select_first + a.select_episodes)
    if a.score_first < sel_range.stop and sel_range.start < a.score_first + a.score_episodes:
        ap.error("the scoring episodes must not overlap the selection episodes")
    try:    # every user mistake is refused here, before anything starts or a folder is made
        check_backend(a.backend, a.address)
        cfg = apply_overrides(load_config(a.config), a.overrides)
        env_cfg = env_config_from(cfg)
        sac_config_from(cfg, env_cfg)
        check_comparable(env_cfg, str(a.config))    # else the selection would refuse the snapshots, after training
        out = a.out or Path("runs") / f"sweep-{cfg['name']}"
        check_sweep_folder(out, cfg, write=False)
    except (OSError, ValueError, TypeError, KeyError, yaml.YAMLError, BackendError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    command = "python -m khalasi_policy.sweep " + " ".join(shlex.quote(x) for x in (argv or sys.argv[1:]))
    try:
        summary = run_sweep(cfg, a.seeds, out, a.backend, a.workers, a.address, command,
                            select_kw=dict(first_episode=a.select_first, episodes=a.select_episodes,
                                           astar_records=a.astar_records, max_steps=a.eval_max_steps),
                            score_first=a.score_first, score_episodes=a.score_episodes)
    except (SweepError, BackendError) as e:      # no snapshots to select from; a cluster that does not answer
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(summary_markdown(summary))
    print(f"wrote {out}/summary.md, summary.json, summary.png, selected.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
