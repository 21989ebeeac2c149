"""scripts/impulse_by_current.py: benchmark episodes split by the current along the leg, one-line errors."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from flows_for_tests import UniformFlow
from khalasi_fixtures import load_script

STORE = Path(__file__).resolve().parents[1] / "results" / "generalisation_n100" / "chunks.jsonl"


@pytest.fixture(scope="module")
def script():
    return load_script("impulse_by_current")


def test_the_along_track_current_is_the_flow_projected_on_the_goal_direction(script):
    flow = UniformFlow(u=0.4, v=0.0)
    assert script.along_track_current(flow, (10, 50), (200, 50), 0.0) == pytest.approx(0.4)
    assert script.along_track_current(flow, (200, 50), (10, 50), 0.0) == pytest.approx(-0.4)
    assert script.along_track_current(flow, (100, 10), (100, 90), 0.0) == pytest.approx(0.0, abs=1e-12)
    diagonal = script.along_track_current(flow, (0, 0), (30, 40), 0.0)
    assert diagonal == pytest.approx(0.4 * 0.6)
    assert math.isnan(script.along_track_current(flow, (5, 5), (5, 5), 0.0))


def test_legs_are_classed_by_the_threshold_and_summarised_per_class(script):
    assert [script.current_class(a, 0.05) for a in (0.3, 0.05, 0.0, -0.049, -0.2, float("nan"))] == \
        ["following", "cross", "cross", "cross", "opposing", "cross"]
    pairs = [(0.3, 50.0, 100.0, 300, 200), (0.3, 70.0, 100.0, 300, 200), (-0.3, 110.0, 100.0, 220, 200)]
    s = script.split(pairs, 0.05)
    assert s["following"]["n"] == 2 and s["following"]["median"] == pytest.approx(0.6)
    assert s["following"]["steps"] == pytest.approx(1.5)
    assert s["opposing"] == {"n": 1, "median": pytest.approx(1.1), "q1": pytest.approx(1.1),
                             "q3": pytest.approx(1.1), "steps": pytest.approx(1.1), "at_target": 0}
    assert s["following"]["at_target"] == 2
    assert s["cross"] == {"n": 0}
    assert "–" in script.markdown({"c": s}, {"c": 0.7}) and "2, 0.60x (0.55-0.65), 1.50x, 2" in \
        script.markdown({"c": s}, {"c": 0.7})


def test_the_shipped_records_split_on_a_gyre(script, capsys):
    assert script.main(["--case", "double_gyre/random"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("| double_gyre/random"))
    counts = [int(cell.split(",")[0]) for cell in row.split("|")[3:6] if cell.strip() != "–"]
    assert sum(counts) == 100            # every episode both reached is in one class
    assert np.all(np.array(counts) > 0)


@pytest.mark.parametrize("args, needle", [
    (["--case", "no_such/case"], "unknown case"),
    (["--store", "/nonexistent/chunks.jsonl"], "no chunk store"),
    (["--case", "double_gyre/random", "--policy", "nobody"], "no episodes both nobody"),
])
def test_a_user_mistake_is_one_line(script, capsys, args, needle):
    assert script.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err


def test_oracle_runs_set_the_least_any_controller_can_spend_beside_each_class(script, tmp_path, capsys):
    pairs = [(0.3, 50.0, 100.0, 300, 200, 20.0), (-0.3, 110.0, 100.0, 220, 200, 95.0),
             (-0.3, 105.0, 100.0, 220, 200, 80.0), (-0.3, 108.0, 100.0, 220, 200)]
    s = script.split(pairs, 0.05)
    assert s["following"]["oracle_n"] == 1 and s["following"]["oracle_above"] == 0
    assert s["opposing"]["n"] == 3 and s["opposing"]["oracle_n"] == 2          # the unsolved one left out
    assert s["opposing"]["oracle_median"] == pytest.approx(0.875) and s["opposing"]["oracle_above"] == 1
    run = {"case": "double_gyre/random", "horizon_s": 750.0, "rows": [
        {"episode": 0, "astar": 1.0, "policy": 1.0,
         "oracle": {"25": {"value": 7.0, "seconds": 1}, "12.5": {"value": 9.0, "seconds": 1}}}]}
    f = tmp_path / "o.json"
    f.write_text(json.dumps(run))
    assert script.oracle_values([f]) == {"double_gyre/random": {0: 9.0}}       # the finest cell's value
    assert script.main(["--case", "double_gyre/random", "--oracle", str(f)]) == 0
    assert "; oracle " in capsys.readouterr().out
    assert script.main(["--case", "double_gyre/random", "--oracle", str(tmp_path / "none.json")]) == 2
    assert capsys.readouterr().err.startswith("impulse_by_current: cannot read the oracle runs")


def test_the_wake_profile_reads_a_shelter_and_a_turning_flow():
    from flows_for_tests import VortexStreet
    physics = load_script("flow_physics")
    uniform = physics.wake_profile(UniformFlow(u=0.4, v=0.0), (20.0, 50.0))
    assert uniform == [(pytest.approx(0.4), pytest.approx(0.0, abs=1e-9))] * 2
    street = physics.wake_profile(VortexStreet(), (50.0,))
    assert street[0][1] > 1.0                     # the street turns the flow: a spread in its direction
