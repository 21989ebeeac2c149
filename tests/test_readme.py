"""The README's generated blocks: the topic table is the contract's, the results summary is results/'s."""
import json
import re
import shutil
from pathlib import Path

import pytest

from khalasi_msgs_py import topic_table_markdown
from khalasi_policy import readme_results
from khalasi_policy.readme_results import ResultsError, render_results, replace_block

README = Path(__file__).resolve().parents[1] / "README.md"
RESULTS = README.parent / "results"
BEGIN, END = "<!-- topics:begin -->", "<!-- topics:end -->"


def _block(text, begin, end):
    assert text.count(begin) == 1 and text.count(end) == 1, f"README needs one {begin} ... {end} block"
    return text.split(begin, 1)[1].split(end, 1)[0]


def test_readme_topic_table_matches_contract():
    table = _block(README.read_text(), BEGIN, END)
    assert table.strip("\n") == topic_table_markdown().strip("\n"), (
        "README topic table is stale; paste khalasi_msgs_py.contract.topic_table_markdown() between the markers")


def test_readme_results_summary_matches_results():
    block = _block(README.read_text(), readme_results.BEGIN, readme_results.END)
    assert block.strip("\n") == render_results(RESULTS).strip("\n"), (
        "README results summary is stale; run `python -m khalasi_policy.readme_results` (make paper does)")


def test_results_summary_follows_the_records(tmp_path):
    """The figures are computed from the records: flipping one episode's outcome moves its cell."""
    shutil.copy(RESULTS / "paper_records.json", tmp_path / "paper_records.json")
    before = render_results(tmp_path)
    blob = json.loads((tmp_path / "paper_records.json").read_text())
    rs = [r for r in blob["records"]
          if r["controller"] == "khalasi" and r["flow"] == "single_cylinder" and r["layout"] == "grid"]
    next(r for r in rs if r["success"]).update(success=False, status="collided")
    (tmp_path / "paper_records.json").write_text(json.dumps(blob))
    after = render_results(tmp_path)
    n_ok = sum(r["success"] for r in rs)
    assert f"{100 * (n_ok + 1) / len(rs):.1f} % (n={len(rs)})" in before
    assert f"{100 * n_ok / len(rs):.1f} % (n={len(rs)})" in after
    assert "target run" not in after                     # tmp_path has no target/: that part is left out


def test_results_block_replacement_and_errors(tmp_path):
    b, e = readme_results.BEGIN, readme_results.END
    assert replace_block(f"a\n{b}\nold\n{e}\nz", "new\n") == f"a\n{b}\nnew\n{e}\nz"
    with pytest.raises(ResultsError, match="exactly one"):
        replace_block("no markers", "new")
    with pytest.raises(ResultsError, match="not found"):
        render_results(tmp_path / "missing")
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n{b}\nstale\n{e}\n")
    shutil.copy(RESULTS / "paper_records.json", tmp_path / "paper_records.json")
    assert readme_results.main(["--results", str(tmp_path), "--readme", str(readme), "--check"]) == 1
    assert readme_results.main(["--results", str(tmp_path), "--readme", str(readme)]) == 0
    assert readme_results.main(["--results", str(tmp_path), "--readme", str(readme), "--check"]) == 0
    assert readme_results.main(["--results", str(tmp_path / "missing"), "--readme", str(readme)]) == 2


def _slug(heading: str) -> str:
    """GitHub's anchor for a markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_readme_and_docs_links_resolve():
    """Every relative link in README.md and docs/*.md names a file that exists and, with #anchor, a heading in it."""
    pages = [README, *sorted((README.parent / "docs").glob("*.md"))]
    assert len(pages) > 5
    bad = []
    for page in pages:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if re.match(r"[a-z]+://", target):
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                bad.append(f"{page.name}: {target} (no such file)")
            elif anchor and dest.suffix == ".md":
                heads = {_slug(h) for h in re.findall(r"^#+ (.+)$", dest.read_text(), flags=re.M)}
                if anchor not in heads:
                    bad.append(f"{page.name}: {target} (no such heading)")
    assert not bad, "broken links:\n" + "\n".join(bad)


def test_readme_stays_a_users_page():
    """The README is for users (<= 16 KiB); the method, history and measurements live in docs/."""
    size = len(README.read_bytes())
    assert size <= 16 * 1024, f"README.md is {size} bytes; move detail to a docs/ page and link it"


def test_the_paper_run_refreshes_the_readme_only_from_the_committed_results_folder(tmp_path):
    b, e = readme_results.BEGIN, readme_results.END
    (tmp_path / "results" / "quick").mkdir(parents=True)
    for sub in ("results", "results/quick"):
        shutil.copy(RESULTS / "paper_records.json", tmp_path / sub / "paper_records.json")
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n{b}\nstale\n{e}\n")
    assert not readme_results.refresh_after_paper(tmp_path / "results" / "quick", tmp_path)   # make paper-quick
    assert "stale" in readme.read_text()
    assert readme_results.refresh_after_paper(tmp_path / "results", tmp_path)
    assert _block(readme.read_text(), b, e).strip("\n") == render_results(tmp_path / "results").strip("\n")
    assert not readme_results.refresh_after_paper(tmp_path / "results", tmp_path / "elsewhere")  # no README there


def test_the_readme_tool_re_renders_the_topic_table_too(tmp_path):
    t_b, t_e = readme_results.TOPICS_BEGIN, readme_results.TOPICS_END
    shutil.copy(RESULTS / "paper_records.json", tmp_path / "paper_records.json")
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n{t_b}\nold table\n{t_e}\n{readme_results.BEGIN}\n{readme_results.END}\n")
    assert readme_results.main(["--results", str(tmp_path), "--readme", str(readme)]) == 0
    assert _block(readme.read_text(), t_b, t_e).strip("\n") == topic_table_markdown().strip("\n")


def test_readme_generalisation_summary_matches_results():
    text = README.read_text()
    block = _block(text, readme_results.GEN_BEGIN, readme_results.GEN_END)
    assert block.strip("\n") == readme_results.render_generalisation(RESULTS).strip("\n"), (
        "README generalisation summary is stale; run `python -m khalasi_policy.readme_results`")


def _gen_blob(episodes, quick, success):
    def case(ok, ratio):
        return {"episodes": episodes, "feasible": episodes - 1, "infeasible": 1,
                "controllers": {"khalasi": {"success_feasible": ok, "statuses_feasible": {"reached": 2, "timed_out": 1},
                                            "impulse_vs_reference": {"n": 2, "mean": ratio, "median": ratio}}}}
    from khalasi_policy.generalisation import CASE_TABLE
    summary = {c.name: case(0.5, 0.9) for c in CASE_TABLE}
    summary["single_cylinder/random"] = case(success, 0.75)
    return {"meta": {"episodes": episodes, "seed": 1700, "quick": quick, "command": "python -m x"},
            "summary": summary}


def test_generalisation_summary_follows_the_records(tmp_path):
    """Cells come from the benchmark's summary; the largest run is the one reported."""
    for n, quick, ok in ((3, True, 1.0), (12, False, 0.25)):
        (tmp_path / f"generalisation_n{n}").mkdir()
        (tmp_path / f"generalisation_n{n}" / "generalisation_records.json").write_text(
            json.dumps(_gen_blob(n, quick, ok)))
    text = readme_results.render_generalisation(tmp_path)
    assert "12 episodes per case" in text and "QUICK" not in text
    row = next(line for line in text.splitlines() if line.startswith("| random layout |"))
    assert row.split(" | ")[1:] == ["50 % · 0.90x", "25 % · 0.75x", "50 % · 0.90x |"]
    assert "timed out 16" in text and "16 of 192 episodes A* cannot finish" in text
    assert "0 of 16 cases reach 95 %, 1 spend at most 0.85x" in text          # the 0.75x single-cylinder case
    (tmp_path / "generalisation_n12" / "generalisation_records.json").unlink()
    assert "QUICK PIPELINE RUN" in readme_results.render_generalisation(tmp_path)
    with pytest.raises(ResultsError, match="generalisation"):
        readme_results.render_generalisation(tmp_path / "none")
