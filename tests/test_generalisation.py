"""The generalisation benchmark: its cases, the weak wakes' physics, the report maths, and a small end-to-end run."""
import json
from dataclasses import replace

import numpy as np
import pytest

from khalasi_flow_sim.lbm import MIN_STABLE_TAU, CylinderFlowConfig
from khalasi_policy import generalisation as gen


def test_case_table_covers_the_issue_and_keeps_training_worlds_out():
    cases = gen.CASE_TABLE
    assert len(cases) == 16 and len({c.name for c in cases}) == 16
    groups = {g: [c for c in cases if c.group == g] for g in ("unseen flow", "unseen layout", "weak current")}
    assert [len(v) for v in groups.values()] == [4, 6, 6]
    assert {c.flow for c in groups["unseen flow"]} == {"double_gyre", "quad_gyre", *gen.OCEAN_FILES}
    assert all(c.layout == "random" for c in groups["unseen flow"])
    for w in gen.WAKES:
        assert {(c.layout, c.inflow_fraction) for c in cases if c.flow == w} == {
            ("l_shaped", 1.0), ("random", 1.0), ("vertical", 0.5), ("vertical", 0.25)}
    # the training world (a wake at full speed, vertical layout) is not a case
    assert not [c for c in cases if c.flow in gen.WAKES and c.layout == "vertical" and c.inflow_fraction == 1.0]
    # each case's 100 episodes have seeds of their own
    ranges = sorted((c.seed, c.seed + gen.EPISODES) for c in cases)
    assert all(a[1] <= b[0] for a, b in zip(ranges, ranges[1:]))


def test_missing_ocean_data_skips_its_cases_without_moving_the_others(tmp_path):
    full, skipped = gen.benchmark_cases(ocean=tmp_path)
    assert {n for n, _ in skipped} == {c.name for c in gen.CASE_TABLE if c.flow in gen.OCEAN_FILES}
    assert all(str(tmp_path) in why for _, why in skipped)
    seeds = {c.name: c.seed for c in gen.CASE_TABLE}
    assert len(full) == 14 and all(c.seed == seeds[c.name] for c in full)
    sub, _ = gen.benchmark_cases(["quad_gyre/random"], ocean=tmp_path)
    assert [c.name for c in sub] == ["quad_gyre/random"] and sub[0].seed == seeds["quad_gyre/random"]
    with pytest.raises(ValueError, match="unknown case"):
        gen.benchmark_cases(["no_such/case"])


@pytest.mark.parametrize("name", gen.WAKES)
def test_weak_wakes_keep_the_eddy_viscosity_and_a_stable_tau(name):
    base = gen.weak_wake_config(name, 1.0)
    for frac, re in ((0.5, 50.0), (0.25, 25.0)):
        cfg = gen.weak_wake_config(name, frac)
        assert cfg.inflow_speed == pytest.approx(0.5 * frac / 0.5 * base.inflow_speed)
        assert cfg.reynolds == pytest.approx(re)
        assert cfg.viscosity == pytest.approx(base.viscosity)
        assert cfg.tau == pytest.approx(base.tau) and cfg.tau > MIN_STABLE_TAU
    # keeping Re 100 at half the speed needs a tau the solver refuses: why the viscosity is kept
    with pytest.raises(ValueError, match="tau"):
        replace(CylinderFlowConfig(layout=base.layout), inflow_speed=0.25)


def rec(ctl, ep, success, impulse=100.0, status=None, valid=True, **kw):
    return {"controller": ctl, "episode_index": ep, "success": success, "thrust_impulse": impulse,
            "status": status or ("reached" if success else "timed_out"), "spawn_valid": valid, **kw}


def test_case_summary_separates_infeasible_episodes_and_pairs_impulses():
    R = gen.REFERENCE
    ref = [rec(R, 0, True, 100), rec(R, 1, True, 200), rec(R, 2, False, status="out_of_bounds"),
           rec(R, 3, True, 50, valid=False)]
    pol = [rec("p", 0, True, 50), rec("p", 1, False, status="collision"), rec("p", 2, True, 10),
           rec("p", 3, True, 40)]
    s = gen.case_summary(ref + pol, [gen.REFERENCE, "p"])
    assert (s["episodes"], s["feasible"], s["infeasible"]) == (4, 2, 2)
    p = s["controllers"]["p"]
    assert p["success_feasible"] == 0.5 and p["success_all"] == 0.75
    assert p["statuses_feasible"] == {"collision": 1, "reached": 1}
    assert p["statuses_infeasible"] == {"reached": 2}
    # pairs: episode 0 (0.5) and episode 3 (spawn invalid, but both reached: 0.8); episode 2 A* failed
    assert p["impulse_vs_reference"]["n"] == 2
    assert p["impulse_vs_reference"]["mean"] == pytest.approx(0.65)
    assert p["impulse_vs_reference"]["median"] == pytest.approx(0.65)
    a = s["controllers"][gen.REFERENCE]
    assert a["success_feasible"] == 1.0 and a["impulse_vs_reference"]["mean"] == 1.0
    with pytest.raises(ValueError, match=gen.REFERENCE):
        gen.case_summary(pol, ["p"])


def test_impulse_ratio_median_and_empty_cases():
    ref = [rec(gen.REFERENCE, i, True, 100) for i in range(3)]
    pol = [rec("p", 0, True, 50), rec("p", 1, True, 60), rec("p", 2, True, 400)]
    st = gen.ratio_stats(gen.impulse_ratios(pol, ref))
    assert st["n"] == 3 and st["mean"] == pytest.approx(1.7) and st["median"] == pytest.approx(0.6)
    none = gen.ratio_stats(gen.impulse_ratios([rec("p", 0, False)], ref))
    assert none["n"] == 0 and np.isnan(none["mean"])


def test_robustness_summary_compares_each_setting_with_the_clean_run():
    recs = [rec("p", i, True, 100.0, setting="clean") for i in range(4)]
    recs += [rec("p", 0, True, 150.0, setting="noise=0.1"), rec("p", 1, True, 110.0, setting="noise=0.1"),
             rec("p", 2, False, setting="noise=0.1", status="collision"), rec("p", 3, False, setting="noise=0.1")]
    s = gen.robustness_summary(recs, ["p"])["p"]
    assert set(s) == {"clean", "noise=0.1"}
    assert s["clean"]["success"] == 1.0 and s["clean"]["impulse_vs_clean"]["mean"] == 1.0
    n = s["noise=0.1"]
    assert n["success"] == 0.5 and n["impulse_mean"] == pytest.approx(130.0)
    assert n["impulse_vs_clean"]["n"] == 2 and n["impulse_vs_clean"]["mean"] == pytest.approx(1.3)
    assert n["statuses"] == {"collision": 1, "reached": 2, "timed_out": 1}
    kinds = gen.robustness_settings()
    assert kinds[0] == ("clean", 0.0) and len(kinds) == 1 + 3 + 3 + 3
    assert gen.setting_env("dropout", 0.3) == {"sensor_dropout": 0.3}
    assert gen.setting_env("noise", 0.05) == {"sensor_noise": 0.05}
    from khalasi_policy.env import EnvConfig
    told = gen.apply_env(EnvConfig(), gen.setting_env("noise_gpr", 0.05))
    assert told.sensor_noise == 0.05 and told.gpr.noise_std == (0.05, 0.05)
    assert gen.apply_env(EnvConfig(), gen.setting_env("noise", 0.05)).gpr == EnvConfig().gpr


def test_cost_projection_from_measured_seconds():
    recs = [{"case": "a", "controller": c, "episode_index": i} for c in ("astar", "p") for i in range(4)]
    cost = gen.cost_summary({("a", "astar"): 40.0, ("a", "p"): 4.0}, recs, cases_full=16, episodes_full=100,
                            workers=2)
    assert cost["seconds_per_episode"] == {"astar": 10.0, "p": 1.0}
    assert cost["projected_full_wall_s"] == pytest.approx(11.0 * 16 * 100 / 2)


def test_cli_refuses_an_unknown_policy_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "g"
    assert gen.main(["--policy", str(tmp_path / "missing.pt"), "--out", str(out)]) == 2
    assert "error:" in capsys.readouterr().err and not out.exists()
    assert gen.main(["--cases", "nope/random", "--out", str(out)]) == 2
    assert not out.exists()


@pytest.mark.slow
def test_end_to_end_one_case_and_the_robustness_curves(tmp_path):
    out = tmp_path / "g"
    args = ["--cases", "quad_gyre/random", "--episodes", "2", "--max-steps", "40", "--workers", "1",
            "--part", "both", "--out", str(out)]
    assert gen.main(args) == 0
    blob = json.loads((out / "generalisation_records.json").read_text())
    recs = blob["records"]
    assert {r["controller"] for r in recs} == {"khalasi", gen.REFERENCE, "go_to_goal:0.35", "naive"}
    assert len(recs) == 4 * 2 and {r["case"] for r in recs} == {"quad_gyre/random"}
    # the same episodes for every controller
    by = {c: sorted((r["episode_index"], r["start"], r["goal"], r["t0"]) for r in recs if r["controller"] == c)
          for c in {r["controller"] for r in recs}}
    assert len({json.dumps(v) for v in by.values()}) == 1
    assert blob["summary"]["quad_gyre/random"]["episodes"] == 2
    md = (out / "generalisation.md").read_text()
    assert "quad_gyre/random" in md and "s per episode" in md
    assert (out / "generalisation.png").stat().st_size > 10_000
    rob = json.loads((out / "robustness.json").read_text())
    assert set(rob["summary"]["khalasi"]) == {gen.setting_name(k, v) for k, v in gen.robustness_settings()}
    assert len(rob["records"]) == 10 * 2
    assert (out / "robustness.png").stat().st_size > 10_000


def test_a_killed_benchmark_resumes_from_its_finished_chunks_and_a_new_policy_file_is_flown_again(tmp_path,
                                                                                                    monkeypatch):
    from khalasi_policy.chunk_store import ChunkStore, controller_fingerprint

    calls = []

    def fake_chunk(case, controller, first, n, **kw):
        calls.append((controller, first))
        if len(calls) == 3 and fail["now"]:
            raise KeyboardInterrupt                       # killed in the middle of the third chunk
        recs = [{"case": case.name, "controller": controller, "episode_index": np.int64(first + i),
                 "thrust_impulse": np.float32(0.5 * (first + i)), "status": "reached"} for i in range(n)]
        return recs, 1.5

    monkeypatch.setattr(gen, "run_chunk", fake_chunk)
    monkeypatch.setattr("khalasi_policy.evaluate._init_worker", lambda **kw: None)
    case = gen.Case("quad_gyre/random", "unseen flow", "quad_gyre", "random", 2700)
    tasks = [t for c in ("astar", "naive") for t in gen.chunked(case, c, 5, 2)]     # 3 chunks each
    fail = {"now": True}
    with pytest.raises(KeyboardInterrupt):
        gen.run_tasks(tasks, 1, store=ChunkStore(tmp_path / "chunks.jsonl"))
    with open(tmp_path / "chunks.jsonl", "a") as f:
        f.write('{"key": "cut short')                      # a line the kill truncated
    fail["now"], calls[:] = False, []
    recs, secs = gen.run_tasks(tasks, 1, store=ChunkStore(tmp_path / "chunks.jsonl"))
    assert calls == [("astar", 4), ("naive", 0), ("naive", 2), ("naive", 4)]     # the two done chunks read back
    fresh, fresh_secs = gen.run_tasks(tasks, 1, store=ChunkStore(tmp_path / "other.jsonl"))
    assert recs == fresh and secs == fresh_secs == {("quad_gyre/random", "astar"): 4.5,
                                                    ("quad_gyre/random", "naive"): 4.5}
    assert type(recs[0]["episode_index"]) is int
    calls[:] = []
    gen.run_tasks(tasks, 1, store=ChunkStore(tmp_path / "chunks.jsonl"))
    assert calls == []                                     # all done: nothing flown
    # a policy file is keyed by its bytes: retrained under the same path, it is flown again
    pol = tmp_path / "p.pt"
    pol.write_bytes(b"one")
    a = controller_fingerprint(str(pol))
    pol.write_bytes(b"two")
    assert controller_fingerprint(str(pol)) != a and controller_fingerprint("astar") == "astar"
    assert controller_fingerprint("khalasi").startswith("khalasi@")
