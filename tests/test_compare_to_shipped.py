"""scripts/compare_to_shipped.py: candidates paired with the shipped policy's and A*'s episodes, each apart."""
import json

from khalasi_fixtures import load_script


def _load():
    return load_script("compare_to_shipped")


def _rec(controller, seed, success, impulse):
    return {"controller": controller, "flow": "single_cylinder", "layout": "vertical", "seed": seed,
            "success": success, "thrust_impulse": impulse}


def test_two_candidates_in_one_run_are_reported_apart(tmp_path, capsys):
    paper = [_rec("khalasi", s, True, 100.0) for s in range(4)] + [_rec("astar", s, True, 200.0) for s in range(4)]
    (tmp_path / "paper.json").write_text(json.dumps({"records": paper}))
    run = tmp_path / "run"
    run.mkdir()
    ours = ([_rec("runs/a.pt", s, True, 150.0) for s in range(4)]
            + [_rec("runs/b.pt", s, s < 2, 50.0) for s in range(4)])
    (run / "records.json").write_text(json.dumps({"records": ours}))
    _load().main([str(run), "--paper", str(tmp_path / "paper.json")])
    rows = [line for line in capsys.readouterr().out.splitlines() if "single_cylinder" in line]
    assert rows == ["| a.pt | single_cylinder | vertical | 4 | 100 % | 100 % | 1.50x on 4 | 0.75x on 4 "
                    "(shipped 0.50x on 4) |",
                    "| b.pt | single_cylinder | vertical | 4 | 100 % | 50 % | 0.50x on 2 | 0.25x on 2 "
                    "(shipped 0.50x on 2) |"]
