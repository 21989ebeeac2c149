"""The README's results summary, rendered from the committed ``results/`` records.

Every figure in the block comes from ``results/paper_records.json`` (the paper's evaluation),
``results/oracle_records.json`` (the oracle's rollouts) and ``results/target/records.json`` (the
20-episode target run); nothing is typed in. ``make paper`` calls :func:`update_readme` after writing
the records, and ``tests/test_readme.py`` checks that the README's block equals :func:`render_results`.
The same call re-renders the README's other generated blocks: the topic table
(``khalasi_msgs_py.topic_table_markdown``) and the generalisation benchmark's summary (from
``results/generalisation_records.json`` at full size, else the largest ``results/generalisation_n*/``
run), so after a contract change or a benchmark run ``python -m khalasi_policy.readme_results``
brings them up to date.

    python -m khalasi_policy.readme_results [--results results] [--readme README.md] [--check]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
TOPICS_BEGIN, TOPICS_END = "<!-- topics:begin -->", "<!-- topics:end -->"
GEN_BEGIN, GEN_END = "<!-- generalisation:begin -->", "<!-- generalisation:end -->"
REPO = Path(__file__).resolve().parents[3]

# The paper's column order; the flows a results folder lacks are left out.
CYLINDERS = ("oscillating_cylinder", "single_cylinder", "double_cylinder")
LAYOUTS = (("vertical", "vertical"), ("l_shaped", "L-shaped"), ("grid", "10 x 10 grid"))
NAMES = {"oscillating_cylinder": "oscillating cylinder", "single_cylinder": "single cylinder",
         "double_cylinder": "double cylinder", "double_gyre": "double gyre", "quad_gyre": "quad gyre",
         "met_arctic20km_2017-02": "MET Arctic (ocean sample)",
         "noaa_rtofs_washington_2024-10": "NOAA RTOFS (ocean sample)"}
# Controller names as the paper pipeline records them, with the README's labels.
ENERGY_ROWS = (("khalasi", "Khalasi"), ("astar", "A* (knows the flow, replans every step)"),
               ("naive", "naive RL (no energy charge)"))


class ResultsError(ValueError):
    """A results folder that cannot be summarised (missing file or records)."""


def _load(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultsError(f"{path}: not found (run `make paper`)") from None
    except json.JSONDecodeError as e:
        raise ResultsError(f"{path}: not JSON ({e})") from None


def _select(records, controller, flow, layout):
    rs = [r for r in records if r["controller"] == controller and r["flow"] == flow and r["layout"] == layout]
    return sorted(rs, key=lambda r: r["episode_index"])


def _pct(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:.1f} %"


def _success(rs) -> float:
    return float(np.mean([r["success"] for r in rs])) if rs else float("nan")


def _energy(rs, key="thrust_impulse"):
    """(mean, std, n) of ``key`` over the successful episodes of ``rs``."""
    e = [r[key] for r in rs if r["success"]]
    return (float(np.mean(e)), float(np.std(e)), len(e)) if e else (float("nan"), float("nan"), 0)


def _pm(m: float, s: float) -> str:
    return "n/a" if not np.isfinite(m) else f"{m:.0f} ± {s:.0f}"


def _efficiency(baseline: float, ours: float) -> float:
    return (baseline - ours) / baseline if np.isfinite(baseline) and baseline > 0 else float("nan")


def _failures(rs) -> str:
    counts: dict[str, int] = {}
    for r in rs:
        if not r["success"]:
            counts[r["status"]] = counts.get(r["status"], 0) + 1
    return ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1])) or "none"


def _table1(records, flows) -> list[str]:
    md = ["Success of the shipped Khalasi policy (Table I; n = episodes):", "",
          "| flow | " + " | ".join(label for _, label in LAYOUTS) + " |", "|---|" + "---:|" * len(LAYOUTS)]
    for f in flows:
        cells = []
        for lay, _ in LAYOUTS:
            rs = [r for r in _select(records, "khalasi", f, lay) if r.get("spawn_valid", True)]
            cells.append(f"{_pct(_success(rs))} (n={len(rs)})" if rs else "–")
        md.append(f"| {NAMES.get(f, f)} | " + " | ".join(cells) + " |")
    return md


def _table2(records, flows, oracle) -> list[str]:
    # The energy episodes are the ones A* ran: the first vertical episodes, the same for every controller.
    n_energy = {f: len(_select(records, "astar", f, "vertical")) for f in flows}
    sizes = sorted(set(n_energy.values()))
    md = ["", f"Thrust impulse (N s, mean ± std over the successful episodes, reached / run) on the first "
          f"{' / '.join(map(str, sizes))} vertical-spawn episodes of each flow, identical start, goal and flow "
          "phase for every controller (Table II):", "",
          "| | " + " | ".join(NAMES.get(f, f) for f in flows) + " |", "|---|" + "---:|" * len(flows)]
    means = {}
    for spec, label in ENERGY_ROWS:
        cells = []
        for f in flows:
            rs = _select(records, spec, f, "vertical")[:n_energy[f]]
            m, s, n = _energy(rs)
            means[(spec, f)] = m
            cells.append(f"{_pm(m, s)} ({n}/{len(rs)})" if rs else "–")
        md.append(f"| {label} | " + " | ".join(cells) + " |")
    ea = [_efficiency(means[("astar", f)], means[("khalasi", f)]) for f in flows]
    en = [_efficiency(means[("naive", f)], means[("khalasi", f)]) for f in flows]
    md.append("| Khalasi's saving vs A* / vs naive | " + " | ".join(
        f"{_pct(a)} / {_pct(b)}" for a, b in zip(ea, en)) + " |")
    md.append("| mean efficiency (the paper's definition) | " + " | ".join(
        _pct(float(np.nanmean([a, b]))) if np.isfinite([a, b]).any() else "n/a" for a, b in zip(ea, en)) + " |")
    if oracle:
        cells = []
        for f in flows:
            rs = oracle.get(f, [])
            m, s, n = _energy(rs)
            cells.append(f"{_pm(m, s)} ({n}/{len(rs)})" if rs else "–")
        md.append("| the [oracle](docs/oracle.md)'s policy, first episodes | " + " | ".join(cells) + " |")
    return md


def _generalisation(records) -> list[str]:
    flows = sorted({r["flow"] for r in records if r["controller"] == "khalasi" and r["layout"] == "random"},
                   key=lambda f: (f not in NAMES, list(NAMES).index(f) if f in NAMES else 0, f))
    if not flows:
        return []
    md = ["", "Generalisation to flows never trained on (random spawn, start and goal >= 50 m apart):", "",
          "| flow | episodes | success | thrust impulse (N s) | failures |", "|---|---:|---:|---:|---|"]
    for f in flows:
        rs = _select(records, "khalasi", f, "random")
        md.append(f"| {NAMES.get(f, f)} | {len(rs)} | {_pct(_success(rs))} | {_pm(*_energy(rs)[:2])} | "
                  f"{_failures(rs)} |")
    return md


def _target(blob) -> list[str]:
    records, meta = blob["records"], blob.get("meta", {})
    flows = [f for f in ("single_cylinder", "double_cylinder", "oscillating_cylinder")
             if _select(records, "khalasi", f, "vertical")]
    md = ["", f"The target run (`results/target/`: vertical spawn, seed {meta.get('seed', '?')}, "
          f"{meta.get('episodes', '?')} episodes per flow, policy chosen beforehand on held-out episodes):", "",
          "| flow | Khalasi success | Khalasi thrust impulse (N s) | A* on the same episodes (N s) | ratio |",
          "|---|---:|---:|---:|---:|"]
    for f in flows:
        k = _select(records, "khalasi", f, "vertical")
        a = _select(records, "astar", f, "vertical")
        mk, _, _ = _energy(k)
        ma, _, _ = _energy(a)
        ratio = f"{mk / ma:.2f}x" if np.isfinite(mk) and np.isfinite(ma) and ma > 0 else "n/a"
        md.append(f"| {NAMES.get(f, f)} | {_pct(_success(k))} | {mk:.0f} | {ma:.0f} | {ratio} |")
    return md


def render_results(results: Path = REPO / "results") -> str:
    """The README's results block (without the markers) rendered from ``results``."""
    results = Path(results)
    paper = _load(results / "paper_records.json")
    records = paper["records"]
    flows = [f for f in CYLINDERS if any(r["flow"] == f for r in records)]
    if not flows:
        raise ResultsError(f"{results / 'paper_records.json'}: no cylinder-flow records")
    oracle_path = results / "oracle_records.json"
    oracle = _load(oracle_path).get("oracle", {}) if oracle_path.exists() else {}
    md = [f"Rendered from `results/` ({paper.get('scale', '?')} scale, seed {paper.get('seed', '?')}, "
          f"{len(records)} episodes) by `khalasi_policy.readme_results`; `results/paper.md` sets each figure "
          "beside the paper's.", ""]
    md += _table1(records, flows)
    md += _table2(records, flows, oracle)
    md += _generalisation(records)
    target = results / "target" / "records.json"
    if target.exists():
        md += _target(_load(target))
    return "\n".join(md) + "\n"


# The generalisation benchmark's wake cases as README rows: (label, layout, inflow fraction) of its case table.
GEN_WAKE_ROWS = (("L-shaped", "l_shaped", 1.0), ("random layout", "random", 1.0), ("half inflow", "vertical", 0.5),
                 ("quarter inflow", "vertical", 0.25))
GEN_TARGET_SUCCESS, GEN_TARGET_IMPULSE = 0.95, 0.85       # issue 17's targets (the gyres' 98 % aside)


def _case_names() -> tuple[dict, list]:
    """({(flow stem, layout, inflow fraction): case name}, [(flow stem, name) of the unseen-flow cases])."""
    from .generalisation import CASE_TABLE

    names = {(Path(c.flow).stem, c.layout, c.inflow_fraction): c.name for c in CASE_TABLE}
    return names, [(Path(c.flow).stem, c.name) for c in CASE_TABLE if c.group == "unseen flow"]


def generalisation_records(results: Path) -> Path | None:
    """The benchmark run the README reports: the full one in ``results/``, else the largest ``generalisation_n*``."""
    full = Path(results) / "generalisation_records.json"
    if full.exists():
        return full
    runs = sorted(Path(results).glob("generalisation_n*/generalisation_records.json"),
                  key=lambda p: int("".join(ch for ch in p.parent.name.split("_n")[-1] if ch.isdigit()) or 0))
    return runs[-1] if runs else None


def _gen_cell(case: dict | None, controller: str) -> str:
    if case is None:
        return "-"
    c = case["controllers"].get(controller)
    if c is None:
        return "-"
    ratio = c["impulse_vs_reference"]
    e = f" · {ratio['median']:.2f}x" if ratio["n"] else ""
    ok = c["success_feasible"]
    return f"{'n/a' if not np.isfinite(ok) else f'{100 * ok:.0f} %'}{e}"


def render_generalisation(results: Path = REPO / "results", controller: str = "khalasi") -> str:
    """The README's generalisation block: the shipped policy's success per benchmark case, from the records."""
    path = generalisation_records(results)
    if path is None:
        raise ResultsError(f"{results}: no generalisation_records.json (run `make generalisation`)")
    blob = _load(path)
    summ, meta = blob["summary"], blob["meta"]
    rel = path.parent.relative_to(REPO) if path.parent.is_relative_to(REPO) else path.parent
    quick = "QUICK PIPELINE RUN, not results: " if meta.get("quick") else ""
    md = [f"{quick}From `{rel}/` ({meta['episodes']} episodes per case, seed {meta['seed']}; every controller in "
          "its `generalisation.md`): the shipped policy's success where A* (full knowledge) arrives · its median "
          "impulse / A*'s:", "",
          "| case | " + " | ".join(NAMES[f] for f in CYLINDERS) + " |", "|---|---:|---:|---:|"]
    names, unseen = _case_names()
    for label, layout, frac in GEN_WAKE_ROWS:
        md.append(f"| {label} | " + " | ".join(_gen_cell(summ.get(names.get((f, layout, frac))), controller)
                                                for f in CYLINDERS) + " |")
    flows = [f"{NAMES[f].split(' (')[0]} {_gen_cell(summ[n], controller)}" for f, n in unseen if n in summ]
    fails: dict = {}
    infeasible = episodes = 0
    mine = [case["controllers"].get(controller, {}) for case in summ.values()]
    at_target = sum(c.get("success_feasible", 0) >= GEN_TARGET_SUCCESS for c in mine)
    cheap = sum(c.get("impulse_vs_reference", {}).get("n", 0) > 0
                and c["impulse_vs_reference"]["median"] <= GEN_TARGET_IMPULSE for c in mine)
    for case in summ.values():
        episodes += case["episodes"]
        infeasible += case["infeasible"]
        for st, n in case["controllers"].get(controller, {}).get("statuses_feasible", {}).items():
            if st != "reached":
                fails[st] = fails.get(st, 0) + n
    why = ", ".join(f"{st.replace('_', ' ')} {n}" for st, n in sorted(fails.items(), key=lambda kv: -kv[1]))
    md += ["", f"Unseen flows: {', '.join(flows)}. Failures, all cases: "
           f"{why or 'none'} ({infeasible} of {episodes} episodes A* cannot finish). "
           f"{at_target} of {len(mine)} cases reach {100 * GEN_TARGET_SUCCESS:.0f} %, "
           f"{cheap} spend at most {GEN_TARGET_IMPULSE}x A*'s impulse."]
    return "\n".join(md) + "\n"


def replace_block(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """``text`` with what lies between the ``begin`` / ``end`` markers replaced by ``block``."""
    if text.count(begin) != 1 or text.count(end) != 1:
        raise ResultsError(f"the README needs exactly one {begin} ... {end} block")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{block.strip(chr(10))}\n{end}{tail}"


def render_readme(text: str, results: Path) -> str:
    """``text`` (a README) with both generated blocks re-rendered: the results summary from ``results`` and,
    where the README has its markers, the topic table from the contract."""
    from khalasi_msgs_py import topic_table_markdown

    text = replace_block(text, render_results(results))
    if TOPICS_BEGIN in text:
        text = replace_block(text, topic_table_markdown(), TOPICS_BEGIN, TOPICS_END)
    if GEN_BEGIN in text:
        text = replace_block(text, render_generalisation(results), GEN_BEGIN, GEN_END)
    return text


def update_readme(readme: Path = REPO / "README.md", results: Path = REPO / "results") -> bool:
    """Rewrite the README's generated blocks (:func:`render_readme`); True when it changed."""
    readme = Path(readme)
    old = readme.read_text()
    new = render_readme(old, results)
    if new != old:
        readme.write_text(new)
    return new != old


def refresh_after_paper(out: Path, repo: Path) -> bool:
    """The paper run's last step: when it wrote ``repo/results`` (the committed results, not ``--quick`` or
    another ``--out``), rewrite ``repo/README.md``'s results block from them. True when the README changed."""
    out, repo = Path(out).resolve(), Path(repo).resolve()
    readme = repo / "README.md"
    if out != repo / "results" or not readme.exists():
        return False
    changed = update_readme(readme, out)
    print(f"{readme}: generated blocks {'updated' if changed else 'unchanged'}", file=sys.stderr)
    return changed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Re-render the README's results summary (from results/) and topic "
                                             "table (from the contract).")
    ap.add_argument("--results", type=Path, default=REPO / "results")
    ap.add_argument("--readme", type=Path, default=REPO / "README.md")
    ap.add_argument("--check", action="store_true", help="exit 1 if the README's block is stale; write nothing")
    a = ap.parse_args(argv)
    try:
        if a.check:
            text = a.readme.read_text()
            stale = render_readme(text, a.results) != text
            print(f"{a.readme}: generated blocks {'stale' if stale else 'up to date'}", file=sys.stderr)
            return int(stale)
        changed = update_readme(a.readme, a.results)
    except (ResultsError, OSError) as e:
        print(f"readme_results: {e}", file=sys.stderr)
        return 2
    print(f"{a.readme}: generated blocks {'updated' if changed else 'unchanged'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
