"""scripts/energy_bound.py: the oracle's value on stored benchmark episodes beside A*'s impulse, one-line errors."""
import json
import math
from pathlib import Path

import pytest
from khalasi_fixtures import load_script

STORE = Path(__file__).resolve().parents[1] / "results" / "generalisation_n100" / "chunks.jsonl"


@pytest.fixture(scope="module")
def script():
    return load_script("energy_bound")


def test_stored_records_index_the_store_by_controller_and_episode(script):
    recs = script.stored_records(STORE, "double_gyre/random")
    assert {"astar_los", "khalasi"} <= set(recs)
    assert sorted(recs["astar_los"]) == list(range(100))
    r = recs["astar_los"][3]
    assert r["case"] == "double_gyre/random" and r["episode_index"] == 3 and len(r["start"]) == 2


def test_a_coarse_oracle_on_one_gyre_episode_is_set_beside_a_stars_impulse(script, tmp_path, capsys):
    out = tmp_path / "bound.json"
    assert script.main(["--case", "double_gyre/random", "--episodes", "1", "--cells", "25", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    ref = script.stored_records(STORE, "double_gyre/random")["astar_los"][0]
    assert len(rows) == 1 and rows[0]["astar"] == ref["thrust_impulse"]
    value = rows[0]["oracle"]["25"]["value"]
    assert math.isfinite(value) and 0 < value < 5 * ref["thrust_impulse"]
    assert "oracle / A* at 25 m" in capsys.readouterr().out


@pytest.mark.parametrize("args, needle", [
    (["--case", "no_such/case"], "unknown case"),
    (["--case", "double_gyre/random", "--policy", "nobody"], "has no astar_los / nobody records"),
])
def test_a_user_mistake_is_one_line(script, capsys, args, needle):
    assert script.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and err.startswith("energy_bound:")


def test_render_tables_saved_runs_finest_cell_first(script, tmp_path, capsys):
    run = {"case": "c/x", "horizon_s": 750.0, "rows": [
        {"episode": 3, "astar": 1000.0, "policy": 1200.0,
         "oracle": {"1.25": {"value": 700.0, "seconds": 1}, "0.625": {"value": 800.0, "seconds": 2}}},
        {"episode": 4, "astar": 2000.0, "policy": None, "oracle": {"5": {"value": 500.0, "seconds": 1}}}]}
    (tmp_path / "a.json").write_text(json.dumps(run))
    assert script.main(["--render", str(tmp_path / "a.json")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2] == "| c/x | 3 | 1000 | 0.80 (0.625 m) | 0.70 (1.25 m) | 1.20 |"
    assert out[3] == "| c/x | 4 | 2000 | 0.25 (5 m) | - | - |"
    assert out[5] == "c/x: oracle / A* median 0.53 over 2 episodes, above 0.85 on 0"
    assert script.main(["--render", str(tmp_path / "missing.json")]) == 2
    assert capsys.readouterr().err.startswith("energy_bound: cannot render")


def test_first_selects_where_a_run_starts_so_runs_can_split_a_case(script, tmp_path, capsys):
    out = tmp_path / "bound.json"
    assert script.main(["--case", "double_gyre/random", "--first", "3", "--episodes", "1", "--cells", "25",
                        "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["episode"] for r in rows] == [3]
    ref = script.stored_records(STORE, "double_gyre/random")["astar_los"][3]
    assert rows[0]["start"] == ref["start"] and rows[0]["astar"] == ref["thrust_impulse"]
    with pytest.raises(SystemExit) as exc:
        script.main(["--case", "double_gyre/random", "--first", "-1"])
    assert exc.value.code == 2 and "--first at least 0" in capsys.readouterr().err


def test_finest_values_keep_each_episodes_finest_cell_whatever_the_file_order(script, tmp_path):
    coarse = {"case": "c/x", "rows": [{"episode": 1, "astar": 100.0, "policy": None,
                                       "oracle": {"1.25": {"value": 80.0, "seconds": 1}}},
                                      {"episode": 2, "astar": 100.0, "policy": None,
                                       "oracle": {"1.25": {"value": 90.0, "seconds": 1}}}]}
    fine = {"case": "c/x", "rows": [{"episode": 1, "astar": 100.0, "policy": None,
                                     "oracle": {"0.625": {"value": 86.0, "seconds": 1}}}]}
    (tmp_path / "a.json").write_text(json.dumps(fine))
    (tmp_path / "b.json").write_text(json.dumps(coarse))
    got = script.finest_values([tmp_path / "a.json", tmp_path / "b.json"])
    assert got == {"c/x": {1: (0.625, 86.0, 100.0), 2: (1.25, 90.0, 100.0)}}
    text = script.render([tmp_path / "a.json", tmp_path / "b.json"])
    assert "c/x: oracle / A* median 0.88 over 2 episodes, above 0.85 on 2" in text
