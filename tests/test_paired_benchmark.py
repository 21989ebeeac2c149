"""scripts/paired_benchmark.py: episodes paired by case and index, feasible = the reference reached, the verdict."""
import json

from khalasi_fixtures import load_script


def _rec(ctl, case, i, ok, imp):
    return {"controller": ctl, "case": case, "episode_index": i, "success": ok, "thrust_impulse": imp}


def _records():
    recs = []
    for i in range(4):                        # case a: A* reaches 0-2; the candidate also reaches 3 (infeasible)
        recs.append(_rec("astar_los", "a", i, i < 3, 100.0))
        recs.append(_rec("inc", "a", i, i < 2, 100.0))
        recs.append(_rec("cand", "a", i, True, [90.0, 100.0, 500.0, 999.0][i]))
    for i in range(2):                        # case b: both reach both, the candidate dearer on one
        recs.append(_rec("astar_los", "b", i, True, 100.0))
        recs.append(_rec("inc", "b", i, True, 100.0))
        recs.append(_rec("cand", "b", i, True, [100.0, 104.0][i]))
    return recs


def test_pairs_only_episodes_all_three_reached_and_counts_successes_on_feasible_ones():
    script = load_script("paired_benchmark")
    per = script.paired(_records(), "inc", "cand")
    assert per["a"] == {"feasible": 3, "incumbent": 2, "candidate": 3, "ratios": [0.9, 1.0]}   # ep 2: inc failed
    assert per["b"]["ratios"] == [1.0, 1.04]
    v = script.verdict(per)
    assert (v["total_candidate"], v["total_incumbent"], v["worst_loss"]) == (5, 4, 0)
    assert v["pooled_median"] == 1.0 and v["case_medians"] == {"a": 0.95, "b": 1.02}
    assert v["replace"]
    assert not script.verdict(per, per_case=1.01)["replace"]            # case b's 1.02 is over a 1.01 cap
    assert not script.verdict(per, pooled=0.99)["impulse_ok"]


def test_a_case_losing_more_than_the_slack_keeps_the_incumbent(tmp_path, capsys):
    script = load_script("paired_benchmark")
    recs = [r for r in _records() if not (r["controller"] == "cand" and r["case"] == "b")]
    recs += [_rec("cand", "b", 0, False, 1.0), _rec("cand", "b", 1, False, 1.0)]
    path = tmp_path / "records.json"
    path.write_text(json.dumps({"records": recs}))
    assert script.main([str(path), "--incumbent", "inc", "--candidate", "cand"]) == 0
    out = capsys.readouterr().out
    assert "(i') feasible successes 3 against 4, a case losing at most 2" in out and "NOT met" in out
    assert out.splitlines()[-1] == "verdict: keep inc"


def test_a_missing_controller_or_file_is_a_one_line_error(tmp_path, capsys):
    script = load_script("paired_benchmark")
    path = tmp_path / "records.json"
    path.write_text(json.dumps({"records": _records()}))
    assert script.main([str(path), "--candidate", "nobody", "--incumbent", "inc"]) == 1
    assert script.main([str(tmp_path / "none.json"), "--candidate", "cand"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("paired_benchmark: ") for line in err)
