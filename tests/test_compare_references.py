"""scripts/compare_references.py: counts and impulse ratios from a chunk store, one-line errors."""
import json

from khalasi_fixtures import load_script


def _chunk(case, controller, first, statuses, impulses):
    key = json.dumps({"case": {"name": case}, "controller": controller, "first": first, "n": len(statuses)})
    recs = [{"episode_index": first + i, "success": s == "reached", "status": s, "thrust_impulse": e}
            for i, (s, e) in enumerate(zip(statuses, impulses))]
    return json.dumps({"key": key, "records": recs, "seconds": 1.0})


def test_counts_the_episodes_both_flew_and_pairs_the_impulses(tmp_path):
    script = load_script("compare_references")
    path = tmp_path / "chunks.jsonl"
    lines = [_chunk("a", "astar", 0, ["reached", "collided", "reached"], [100.0, 5.0, 200.0]),
             _chunk("a", "astar_los", 0, ["reached", "reached", "reached"], [110.0, 300.0, 200.0]),
             _chunk("a", "astar_los", 3, ["reached"], [50.0]),             # the old reference never flew it
             _chunk("b", "khalasi@0123456789abcdef", 0, ["reached"], [1.0]),
             '{"key": "cut short']
    path.write_text("\n".join(lines))
    rows = script.compare(script.load_records(path), "astar", "astar_los")
    assert rows == [{"case": "a", "episodes": 3, "old": 2, "new": 3, "ratio": 1.05}]
    md = script.markdown(rows, "astar", "astar_los")
    assert "| a | 3 | 2 | 3 | 1.050 |" in md and "| all | 3 | 2 | 3 | |" in md


def test_a_missing_store_or_no_shared_episode_is_a_one_line_error(tmp_path, capsys):
    script = load_script("compare_references")
    assert script.main([str(tmp_path / "none.jsonl")]) == 2
    (tmp_path / "c.jsonl").write_text(_chunk("a", "astar", 0, ["reached"], [1.0]) + "\n")
    assert script.main([str(tmp_path / "c.jsonl")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("error:") for e in err)
