"""The generalist's selection rule (scripts/select_generalist.py): every evaluation episode weighs the same."""
import pytest
import yaml
from khalasi_fixtures import load_script


def _load():
    return load_script("select_generalist")


def _run(tmp_path, name, rows, fam):
    run = tmp_path / name
    (run / "snapshots").mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"train": {"eval_episodes_per_flow": 10}, "family": fam}))
    lines = ["env_steps,updates,flow,success,thrust_impulse_mean,electrical_mean,steps_mean"]
    for steps, flow, succ, imp in rows:
        lines.append(f"{steps},0,{flow},{succ},{imp},0,0")
        (run / "snapshots" / f"policy_{steps:08d}.pt").write_bytes(b"")
    (run / "eval.csv").write_text("\n".join(lines) + "\n")
    return run


def test_held_out_groups_weigh_by_their_world_counts_and_the_best_key_wins(tmp_path, capsys):
    sel = _load()
    fam = {"eval_worlds": 30, "eval_calm": 10, "eval_wakes": 20}
    # at 40k: 10 vertical at 1.0, 30 family at 0.5, 10 calm at 1.0, 20 wakes at 0.0 -> (10 + 15 + 10) / 70 = 0.5
    # at 80k: vertical 0.5, family 0.5, calm 0.5, wakes 1.0 -> (5 + 15 + 5 + 20) / 70 = 0.643
    run = _run(tmp_path, "a", [(40000, "single_cylinder", 1.0, 100), (40000, "family", 0.5, 100),
                               (40000, "calm", 1.0, 100), (40000, "wake", 0.0, 0),
                               (80000, "single_cylinder", 0.5, 200), (80000, "family", 0.5, 200),
                               (80000, "calm", 0.5, 200), (80000, "wake", 1.0, 200)], fam)
    ks = sel.keys(run)
    assert [k[2] for k in ks] == [40000, 80000]
    assert abs(ks[0][0] - 0.5) < 1e-6 and abs(ks[1][0] - 45 / 70) < 1e-6
    sel.main([str(run)])
    assert "candidate: a at 80000 env steps" in capsys.readouterr().out
    # weighed like a named flow (10 episodes), the wake row would tie the two at 35/60 and the lower impulse
    # would pick 40k: the held-out wakes' own count decides
    sel.plot([run], tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 0


def test_a_folder_that_is_not_a_run_is_a_one_line_error(tmp_path, capsys):
    sel = _load()
    with pytest.raises(SystemExit) as e:
        sel.main([str(tmp_path / "nowhere")])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "not a training run folder" in err and "Traceback" not in err


def test_the_screen_keeps_the_cheapest_evaluations_within_the_slack_of_the_best(tmp_path, capsys):
    sel = _load()
    fam = {"eval_worlds": 0, "eval_calm": 0, "eval_wakes": 0}
    # one flow, 10 episodes: success 1.0 / 0.9 / 0.8 / 1.0 at 120k-210k; 90k is before --from
    rows = [(90000, "single_cylinder", 1.0, 50), (120000, "single_cylinder", 1.0, 300),
            (150000, "single_cylinder", 0.9, 200), (180000, "single_cylinder", 0.8, 100),
            (210000, "single_cylinder", 1.0, 300)]
    run = _run(tmp_path, "r", rows, fam)
    got = sel.screen(run, 2, 120000, 1)
    # 180k is two episodes below the best (out at slack 1); of 120k, 150k, 210k the cheapest, then the later tie
    assert [k[2] for k in got] == [150000, 210000]
    assert [k[2] for k in sel.screen(run, 2, 120000, 2)] == [180000, 150000]
    assert sel.screen(run, 2, 300000, 2) == []
    sel.main([str(run), "--screen", "2", "--slack", "1"])
    out = capsys.readouterr().out
    assert "screened: r at 150000 env steps" in out and "screened: r at 210000 env steps" in out
    assert "candidate:" not in out


def test_the_screen_excludes_evaluations_already_flown_but_keeps_them_in_the_best(tmp_path, capsys):
    sel = _load()
    fam = {"eval_worlds": 0, "eval_calm": 0, "eval_wakes": 0}
    rows = [(120000, "single_cylinder", 1.0, 300), (150000, "single_cylinder", 1.0, 200),
            (180000, "single_cylinder", 0.8, 100), (210000, "single_cylinder", 0.9, 250)]
    run = _run(tmp_path, "r", rows, fam)
    # 150k flown: out of the pick; its 1.0 still sets the best, so 180k (two below) stays out at slack 1
    assert [k[2] for k in sel.screen(run, 2, 120000, 1, exclude=[150000])] == [210000, 120000]
    sel.main([str(run), "--screen", "1", "--slack", "1", "--exclude", "150000", "--exclude", "210000"])
    out = capsys.readouterr().out
    assert "screened: r at 120000 env steps" in out and "150000 env steps (" not in out


def test_a_cells_row_weighs_by_its_eval_cells_worlds(tmp_path):
    sel = _load()
    # 10 vertical at 1.0 and 40 cells worlds at 0.5: (10 + 20) / 50 = 0.6 (weighed as a named flow: 0.75)
    run = _run(tmp_path, "c", [(40000, "single_cylinder", 1.0, 100), (40000, "cells", 0.5, 100)],
               {"eval_cells": 40})
    assert abs(sel.keys(run)[0][0] - 0.6) < 1e-6
