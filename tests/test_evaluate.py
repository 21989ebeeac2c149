"""evaluate_controller(): determinism and chunking; the evaluation CLI; the paper report's quick pipeline."""
import importlib.util
import json
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from flows_for_tests import VortexStreet
from khalasi_policy import GoToGoalController, load_policy
from khalasi_policy.planning import AStarController
from khalasi_policy.env import EnvConfig
from khalasi_policy.evaluate import check_comparable, main as evaluate_main
from khalasi_policy.evaluation import evaluate_controller

REPO = Path(__file__).resolve().parents[1]


def strip(recs):
    return [{k: v for k, v in r.items()} for r in recs]


@pytest.mark.parametrize("make", [GoToGoalController, pytest.param(AStarController, marks=pytest.mark.slow),
                                  pytest.param(lambda: load_policy("khalasi"), marks=pytest.mark.slow)],
                         ids=["go_to_goal", "astar", "khalasi"])
def test_evaluate_is_deterministic_for_a_seed_and_chunks_match_one_call(make):
    flow = VortexStreet()
    base = getattr(make(), "env_config", EnvConfig())   # a policy flies the observation it was trained on
    cfg = replace(base, max_steps=120)              # short episodes: determinism, not success, is tested
    a = evaluate_controller(make(), flow, "vertical", episodes=3, seed=11, config=cfg)
    b = evaluate_controller(make(), flow, "vertical", episodes=3, seed=11, config=cfg)
    assert strip(a) == strip(b)
    assert all(r["steps"] > 50 and r["thrust_impulse"] > 0 for r in a)
    c = evaluate_controller(make(), flow, "vertical", episodes=3, seed=12, config=cfg)
    assert [r["start"] for r in c] != [r["start"] for r in a]
    # episodes 1..2 as their own chunk are the same episodes as in the one call
    d = evaluate_controller(make(), flow, "vertical", episodes=2, seed=11, first_episode=1, config=cfg)
    assert strip(d) == strip(a[1:])
    assert [r["episode_index"] for r in d] == [1, 2] and [r["seed"] for r in d] == [12, 13]


def test_policy_with_another_vessel_or_step_is_refused():
    check_comparable(EnvConfig(), "ok")
    with pytest.raises(ValueError, match="dt"):
        check_comparable(replace(EnvConfig(), dt=0.25), "p")


def read(out):
    blob = json.loads((out / "records.json").read_text())
    return blob, (out / "summary.csv").read_text(), (out / "summary.md").read_text()


@pytest.mark.slow
def test_cli_quick_writes_records_summary_and_markdown(tmp_path, capsys):
    out = tmp_path / "ev"
    args = ["--controllers", "go_to_goal", "drift", "--flows", "quad_gyre", "--layouts", "random", "vertical",
            "--quick", "--seed", "3", "--max-steps", "200", "--out", str(out)]
    assert evaluate_main(args) == 0
    blob, csv_text, md = read(out)
    recs = blob["records"]
    assert len(recs) == 2 * 2 * 2        # 2 controllers x 2 layouts x 2 episodes (--quick)
    assert {r["controller"] for r in recs} == {"go_to_goal", "drift"}
    assert {r["layout"] for r in recs} == {"random", "vertical"}
    assert all(r["flow"] == "quad_gyre" and r["seed"] in (3, 4) and r["steps"] <= 200 for r in recs)
    assert blob["meta"]["max_steps"] == 200
    assert csv_text.splitlines()[0].startswith("controller,flow,layout,episodes,success")
    assert len(csv_text.strip().splitlines()) == 1 + 4
    assert "| go_to_goal | quad_gyre | random | 2 |" in md
    # two worker processes give the same records
    out2 = tmp_path / "ev2"
    assert evaluate_main(args[:-1] + [str(out2), "--workers", "2", "--chunk", "1"]) == 0
    assert read(out2)[0]["records"] == recs
    # a held-out slice: episode 1 of seed 3 alone is the second episode of the run above
    out3 = tmp_path / "ev3"
    assert evaluate_main(args[:-1] + [str(out3), "--first-episode", "1"]) == 0
    later = [r for r in read(out3)[0]["records"] if r["episode_index"] == 1]
    assert later and later == [r for r in recs if r["episode_index"] == 1]


def test_cli_rejects_unknown_controller_and_flow(tmp_path, capsys):
    assert evaluate_main(["--controllers", "no_such_policy", "--flows", "quad_gyre", "--out", str(tmp_path)]) == 2
    assert "no_such_policy" in capsys.readouterr().err
    assert evaluate_main(["--controllers", "drift", "--flows", "no_such_flow", "--out", str(tmp_path)]) == 2
    assert evaluate_main(["--controllers", "go_to_goal:1.5", "--flows", "quad_gyre", "--out", str(tmp_path)]) == 2
    assert "go_to_goal:CRUISE" in capsys.readouterr().err


def test_the_package_function_is_not_shadowed_by_the_cli_module():
    import khalasi_policy
    import khalasi_policy.evaluate as cli                       # what make_controller's callers import
    from khalasi_policy import evaluate_controller, summarize

    assert callable(evaluate_controller) and evaluate_controller.__module__ == "khalasi_policy.evaluation"
    assert khalasi_policy.evaluate is cli and not callable(cli)  # the name `evaluate` is the CLI module only
    recs = evaluate_controller(GoToGoalController(), VortexStreet(), "vertical", episodes=1, seed=0,
                               config=replace(EnvConfig(), max_steps=5))
    assert summarize(recs)["episodes"] == 1


def test_go_to_goal_cruise_spec():
    from khalasi_policy.evaluate import make_controller
    ctl, _ = make_controller("go_to_goal:0.35")
    assert ctl.cruise == 0.35 and make_controller("go_to_goal")[0].cruise == 0.25


@pytest.mark.slow
def test_paper_script_quick_pipeline_writes_tables_and_figures(tmp_path, monkeypatch):
    from khalasi_policy.report import run as paper
    tiny = dict(paper.SCALES["quick"], vertical=1, l_shaped=1, grid=1, energy=1, traj=1, oracle=1,
                converge_levels=2, converge_seconds=2.0)
    monkeypatch.setitem(paper.SCALES, "quick", tiny)
    out = tmp_path / "paper"
    assert paper.main(["--quick", "--out", str(out), "--workers", "1", "--cylinders", "single_cylinder",
                       "--no-general", "--khalasi", "missing-policy.pt", "--naive", "missing-policy.pt",
                       "--allow-standin"]) == 0
    md = (out / "paper.md").read_text()
    for section in ("Table I", "Table II", "oracle lower bound", "Energy oracle: convergence", "Fig. 5", "Fig. 6",
                    "Generalisation", "Cost of this run", "stand-in"):
        assert section in md, section
    for png in ("fig5_trajectories.png", "fig6_grid.png"):
        assert (out / png).stat().st_size > 10_000
    blob = json.loads((out / "paper_records.json").read_text())
    assert {r["controller"] for r in blob["records"]} == {"go_to_goal", "astar", "astar_fixed"}
    assert "A*, constant 0.6 m/s" in md
    assert blob["oracle"]["single_cylinder"][0]["oracle_value"] >= 0
    assert len(blob["oracle_convergence"]["single_cylinder"]) >= 1
    with pytest.raises(SystemExit, match="cannot load"):
        paper.main(["--quick", "--out", str(out), "--khalasi", "missing-policy.pt"])
    # --oracle-only solves the oracle next to these records; --reuse-oracle re-renders without solving
    args = ["--quick", "--out", str(out), "--cylinders", "single_cylinder", "--khalasi", "missing-policy.pt",
            "--naive", "missing-policy.pt", "--allow-standin", "--oracle-only"]
    assert paper.main(args) == 0
    first = (out / "oracle.md").read_text()
    assert "oracle lower bound" in first and "| go_to_goal |" in first
    assert "## Converged lower bound on episode 0" in first

    def no_solving(*_a, **_k):
        raise AssertionError("--reuse-oracle solved the oracle again")

    monkeypatch.setattr(paper, "run_oracle", no_solving)
    assert paper.main(args + ["--reuse-oracle"]) == 0
    assert (out / "oracle.md").read_text() == first
    # scripts/converge_oracle.py goes on from the saved table (one level more), resumably, and the render shows it
    spec = importlib.util.spec_from_file_location("converge_script", REPO / "scripts" / "converge_oracle.py")
    converge = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "converge_script", converge)     # its worker processes pickle _converge
    spec.loader.exec_module(converge)
    records = out / "oracle_records.json"
    before = json.loads(records.read_text())["oracle_convergence"]["single_cylinder"]
    cargs = ["--records", str(records), "--flows", "single_cylinder", "--levels", str(len(before) + 1),
             "--state", str(tmp_path / "state")]
    assert converge.main(cargs) == 0
    after = json.loads(records.read_text())["oracle_convergence"]["single_cylinder"]
    assert after[:len(before)] == before and len(after) == len(before) + 1 and after[-1]["cap_s"] == 4000.0
    assert json.loads((tmp_path / "state" / "single_cylinder_bicubic.json").read_text()) == after
    assert converge.main(cargs) == 0                                  # at its level limit: nothing more
    assert json.loads(records.read_text())["oracle_convergence"]["single_cylinder"] == after
    assert paper.main(args + ["--reuse-oracle"]) == 0
    assert "refined further by `scripts/converge_oracle.py`" in (out / "oracle.md").read_text()
    # another scheme keeps its own table (one level here), rendered as a cross-check beside the records' own
    assert converge.main(["--records", str(records), "--flows", "single_cylinder", "--levels", "1", "--state",
                          str(tmp_path / "state"), "--interpolation", "monotone", "--scheme", "split"]) == 0
    split = json.loads(records.read_text())["oracle_convergence_monotone_split"]["single_cylinder"]
    assert [(r["scheme"], r["interpolation"], r["cell_m"]) for r in split] == [("split", "monotone", 5.0)]
    assert paper.main(args + ["--reuse-oracle"]) == 0
    md = (out / "oracle.md").read_text()
    assert '`interpolation="monotone"`, `scheme="split"`' in md and "Values side by side" in md
    own = {r["cell_m"]: f"{r['value_Ns']:.1f}" for r in after}.get(5.0, "-")
    assert f"| Static single cylinder | 5 | {own} | {split[0]['value_Ns']:.1f} |" in md
    with pytest.raises(SystemExit):
        converge.main(["--records", str(records), "--scheme", "split"])      # split needs a monotone scheme
    assert converge.main(["--records", str(tmp_path / "missing.json")]) == 1


def test_converged_bound_table_takes_the_finest_converged_level_and_flags_a_controller_below_it():
    from khalasi_policy.report import markdown as paper

    def level(cell, value, change, converged=False):
        return {"cell_m": cell, "value_Ns": value, "change": change, "converged": converged}

    conv = {"single_cylinder": [level(5.0, 300.0, float("nan")), level(2.5, 250.0, 0.2)],
            "double_cylinder": [level(5.0, 200.0, float("nan")), level(2.5, 198.0, 0.01, True)]}
    others = {"monotone_split": {"single_cylinder": [level(1.25, 240.0, 0.015, True)],
                                 "double_cylinder": [level(0.625, 190.0, 0.01, True)]},
              "monotone": {"oscillating_cylinder": [level(0.625, 100.0, 0.1)]}}

    def rec(ctl, flow, energy, success=True, idx=0):
        return {"controller": ctl, "flow": flow, "layout": "vertical", "episode_index": idx,
                "success": success, "thrust_impulse": energy}

    records = [rec("astar", "single_cylinder", 480.0), rec("astar", "single_cylinder", 10.0, idx=1),
               rec("astar", "double_cylinder", 150.0), rec("astar", "oscillating_cylinder", 900.0, success=False)]
    oracle = {"single_cylinder": [rec("oracle", "single_cylinder", 300.0)]}
    cyl = ["oscillating_cylinder", "single_cylinder", "double_cylinder"]
    md = "\n".join(paper.converged_bounds(oracle, conv, others, records, ["astar"], cyl))
    assert ("| converged lower bound | not converged (finest 100.0 at 0.625 m) | **240.0** (monotone split, 1.25 m"
            in md)
    assert "**190.0** (monotone split, 0.625 m" in md                  # finer than the bicubic table's 2.5 m
    assert "| astar | - | 480.0 (2.0 x) | 150.0 (0.8 x) **below the bound** |" in md   # episode 0 only
    assert "| oracle policy rolled out | n/a | 300.0 (1.2 x) | n/a |" in md


def test_cli_evaluates_on_the_training_family_by_spec(tmp_path, monkeypatch):
    """family:SEED and wake:SEED are flows like any other on the command line (held-out worlds are how a
    setting is tuned away from the benchmark); neither takes the NetCDF loader's parameters."""
    import khalasi_flow_sim.wake_family as wake_family
    from khalasi_policy.evaluate import load_flow

    built = {}

    def fake_wake(name, progress=True):               # a wake takes ~30 s to build: check only the call
        built[name] = progress
        return load_flow("quad_gyre")

    monkeypatch.setattr(wake_family, "make_wake_flow", fake_wake)
    load_flow("wake:1000003")
    assert built == {"wake:1000003": False}
    out = tmp_path / "fam"
    assert evaluate_main(["--controllers", "go_to_goal", "--flows", "family:1000001", "--layouts", "random",
                          "--episodes", "1", "--max-steps", "30", "--out", str(out)]) == 0
    assert read(out)[0]["records"][0]["flow"] == "family:1000001"
