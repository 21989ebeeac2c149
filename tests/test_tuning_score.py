"""scripts/tuning_score.py: counts reached, the episode-weighted impulse, the rule's winner, one-line errors."""
import json

from khalasi_fixtures import load_script


def _run(folder, recs):
    folder.mkdir()
    records = [{"controller": c, "success": r[1], "thrust_impulse": r[2], "flow": r[3] if len(r) > 3 else "f",
                "seed": r[4] if len(r) > 4 else i} for i, r in enumerate(recs) for c in [r[0]]]
    (folder / "records.json").write_text(json.dumps({"meta": {}, "timing": {}, "records": records}))
    return folder


def test_impulse_is_weighted_by_reached_episodes_across_folders_and_ties_go_to_the_lower_impulse(tmp_path):
    script = load_script("tuning_score")
    v = _run(tmp_path / "vertical", [("a", True, 100.0), ("a", True, 200.0), ("a", False, 9e9),
                                     ("b", True, 120.0), ("b", False, 1.0), ("b", True, 130.0)])
    w = _run(tmp_path / "wakes", [("a", True, 400.0), ("b", True, 300.0)])
    s = script.score([v, w])
    assert (s["a"]["reached"], s["a"]["episodes"]) == (3, 4)
    assert s["a"]["impulse"] == (100 + 200 + 400) / 3          # not the mean of the two folders' means
    assert s["b"]["impulse"] == (120 + 130 + 300) / 3
    assert script.winner(s) == "b"                              # 3 each: b spends less
    assert script.winner({"a": {"reached": 3, "impulse": 5.0}, "b": {"reached": 4, "impulse": 9.0}}) == "b"
    tie = {"a": {"reached": 3, "impulse": 5.0}, "b": {"reached": 3, "impulse": 5.0}}
    assert script.winner(tie, incumbent="b") == "b" and script.winner(tie, incumbent="a") == "a"


def test_a_missing_folder_or_unknown_incumbent_is_a_one_line_error(tmp_path, capsys):
    script = load_script("tuning_score")
    try:
        script.main([str(tmp_path / "none")])
    except SystemExit as e:
        assert "no records.json" in str(e)
    else:
        raise AssertionError("a missing folder must stop with a message")
    v = _run(tmp_path / "v", [("a", True, 1.0)])
    assert script.main([str(v), "--against", "z"]) == 1
    assert capsys.readouterr().err.strip().count("\n") == 0


def test_a_cap_on_one_sets_impulse_puts_a_costlier_controller_out_of_the_running(tmp_path, capsys):
    """--cap SET=RATIO: more reached does not win if the SET folders' impulse is above RATIO x the incumbent's."""
    script = load_script("tuning_score")
    folders = [_run(tmp_path / "inc_vertical", [("inc", True, 100.0), ("inc", False, 1.0)]),
               _run(tmp_path / "inc_upstream", [("inc", False, 1.0)]),
               _run(tmp_path / "hard_vertical", [("hard", True, 130.0), ("hard", True, 130.0)]),
               _run(tmp_path / "hard_upstream", [("hard", True, 500.0)]),
               _run(tmp_path / "mild_vertical", [("mild", True, 104.0), ("mild", False, 1.0)]),
               _run(tmp_path / "mild_upstream", [("mild", True, 500.0)])]
    s = script.score(folders)
    assert script.set_impulse(s["hard"], "_vertical") == 130.0
    assert script.over_cap(s, "inc", "_vertical", 1.05) == {"hard": 1.3}
    args = [str(f) for f in folders] + ["--against", "inc"]
    assert script.main(args) == 0 and capsys.readouterr().out.splitlines()[-1] == "winner: hard"
    assert script.main(args + ["--cap", "_vertical=1.05"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1] == "winner: mild" and "hard: 3 of 3" in out and "[out: 1.300x" in out
    assert script.main(args + ["--cap", "_vertical"]) == 1
    assert "SET=RATIO" in capsys.readouterr().err


def test_a_per_flow_cap_catches_a_flow_that_a_pooled_mean_hides(tmp_path, capsys):
    """--cap-per-flow SET=RATIO: 1.2x on one flow and 0.9x on another pass a pooled 1.05 cap but not a per-flow one."""
    script = load_script("tuning_score")
    inc = [("inc", True, 100.0, "a", 1), ("inc", True, 100.0, "b", 2), ("inc", False, 1.0, "c", 3)]
    folders = [_run(tmp_path / "inc_vertical", inc),
               _run(tmp_path / "x_vertical", [("x", True, 120.0, "a", 1), ("x", True, 90.0, "b", 2),
                                                     ("x", True, 100.0, "c", 3)]),
               _run(tmp_path / "y_vertical", [("y", True, 101.0, "a", 1), ("y", False, 1.0, "b", 2)])]
    assert script.flow_ratios(folders, "inc", "_vertical") == {"x": {"a": 1.2, "b": 0.9}, "y": {"a": 1.01}}
    args = [str(f) for f in folders] + ["--against", "inc"]
    assert script.main(args + ["--cap", "_vertical=1.06"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "winner: x"         # pooled: 103.3 against 100
    assert script.main(args + ["--cap-per-flow", "_vertical=1.05"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1] == "winner: inc" and "[out: 1.200x the incumbent's impulse on a in *_vertical]" in out


def test_plot_tuning_names_sets_after_the_controller_and_writes_the_figure(tmp_path):
    plot = load_script("plot_tuning")
    folders = [_run(tmp_path / "inc_vertical", [("runs/x/inc.pt", True, 100.0), ("runs/x/inc.pt", False, 1.0)]),
               _run(tmp_path / "inc_upstream", [("runs/x/inc.pt", True, 300.0)]),
               _run(tmp_path / "f0.8_vertical", [("runs/x/f0.8.pt", True, 110.0)])]
    ctls, sets, cells = plot.table(folders)
    assert ctls == ["inc", "f0.8"] and set(sets) == {"vertical", "upstream"}
    assert cells[("inc", "vertical")] == (1, 2, 100.0) and ("f0.8", "upstream") not in cells
    plot.plot(folders, tmp_path / "fig.png")
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
