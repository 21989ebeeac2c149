"""The Ray backend on a local 2-CPU Ray: the same records as the process pool; a two-seed sweep end to end.

One Ray session serves the whole module (starting Ray costs seconds); the
backend reuses a session the caller has opened.
"""
import json
import sys

import numpy as np
import pytest
import yaml

from khalasi_policy.evaluate import main as evaluate_main
from khalasi_policy.evaluate import run_jobs


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_tasks_give_the_process_pools_records(local_ray):
    # a policy, a baseline that plans on the true flow, and go-to-goal; two layouts; partial last chunks;
    # a held-out offset; trajectories: every field of every record must agree
    jobs = [("khalasi", "quad_gyre", "random"), ("astar", "quad_gyre", "vertical"),
            ("go_to_goal", "double_gyre", "vertical")]
    kw = dict(seed=5, chunk=2, max_steps=40, first_episode=4, trajectories=True)
    pool, _ = run_jobs(jobs, 3, workers=2, **kw)
    on_ray, timing = run_jobs(jobs, 3, workers=2, backend="ray", **kw)
    assert len(pool) == 9 and [r["episode_index"] for r in pool[:3]] == [4, 5, 6]
    assert on_ray == pool
    assert json.dumps(on_ray) == json.dumps(pool)      # bit-identical floats, not merely ==
    assert set(timing) >= {"/".join(j) for j in jobs}
    # Ray reuses its worker processes: each built its flows and controllers once, not once per task
    ray = local_ray

    @ray.remote(num_cpus=1)
    def cached():
        from khalasi_policy import evaluate
        return sorted(evaluate._CONTROLLERS), sorted(f for f, _ in evaluate._FLOWS)
    seen = ray.get([cached.remote() for _ in range(4)])
    assert any(c for c, _ in seen)


@pytest.mark.slow
def test_evaluate_cli_on_ray_writes_what_the_local_cli_writes(local_ray, tmp_path, capsys):
    base = ["--controllers", "go_to_goal", "drift", "--flows", "quad_gyre", "--layouts", "vertical",
            "--episodes", "3", "--chunk", "1", "--seed", "2", "--max-steps", "60"]
    assert evaluate_main(base + ["--out", str(tmp_path / "local")]) == 0
    assert evaluate_main(base + ["--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0
    local = json.loads((tmp_path / "local" / "records.json").read_text())
    on_ray = json.loads((tmp_path / "ray" / "records.json").read_text())
    assert on_ray["records"] == local["records"] and on_ray["meta"]["backend"] == "ray"
    assert (tmp_path / "ray" / "summary.md").read_text() == (tmp_path / "local" / "summary.md").read_text()


def test_without_ray_the_backend_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)        # import ray now raises ImportError
    out = tmp_path / "ev"
    assert evaluate_main(["--controllers", "drift", "--flows", "quad_gyre", "--backend", "ray",
                          "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install -e '.[ray]'" in err[0]
    assert not out.exists()
    from khalasi_policy.sweep import main as sweep_main
    assert sweep_main(["--config", "nope.yaml", "--seeds", "0", "--backend", "ray", "--out", str(out)]) == 2
    assert "pip install -e '.[ray]'" in capsys.readouterr().err
    assert evaluate_main(["--controllers", "drift", "--address", "auto", "--out", str(out)]) == 2
    assert "--backend ray" in capsys.readouterr().err and not out.exists()


# ---- the sweep --------------------------------------------------------------------------------
TINY = {"name": "tiny", "seed": 0, "flows": ["double_gyre"],
        "env": {"layout": "vertical", "reward": "khalasi", "grid_size": 8, "extent": 32.0},
        "sac": {"buffer_size": 2000, "batch_size": 32, "hidden": 32},
        "train": {"total_env_steps": 240, "num_envs": 4, "warmup_steps": 80, "eval_every": 120,
                  "eval_episodes_per_flow": 1, "checkpoint_every": 80, "log_every": 40}}


@pytest.mark.slow
def test_two_seed_sweep_on_local_ray_trains_selects_summarises_and_resumes(local_ray, tmp_path, capsys):
    import torch
    from khalasi_policy.sweep import main as sweep_main

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "sweep"
    args = ["--config", str(cfg), "--seeds", "0", "1", "--out", str(out), "--backend", "ray",
            "--select-episodes", "2", "--score-episodes", "2", "--eval-max-steps", "40",
            "--astar-records", str(tmp_path / "none.json")]
    assert sweep_main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["seeds"]) == {"0", "1"}
    weights = []
    for s in ("0", "1"):
        run = out / f"seed_{s}"
        assert yaml.safe_load((run / "config.yaml").read_text())["seed"] == int(s)
        assert yaml.safe_load((run / "config.yaml").read_text())["train"]["threads"] == 1
        snaps = sorted((run / "snapshots").glob("policy_*.pt"))
        assert [p.name for p in snaps] == ["policy_00000120.pt", "policy_00000240.pt"]
        assert summary["seeds"][s]["snapshots"] == 2 and summary["seeds"][s]["env_steps"] == 240
        assert summary["seeds"][s]["selected"] in {str(p) for p in snaps}
        weights.append(torch.load(run / "checkpoint.pt", weights_only=True)["agent"])
    # the seed reaches the run: two seeds, two different networks
    assert any(not torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    sel = json.loads((out / "selected.json").read_text())
    assert sel["selected"] in {summary["seeds"][s]["selected"] for s in ("0", "1")}
    records = json.loads((out / "selection_records.json").read_text())["records"]
    assert {r["episode_index"] for r in records} == {20, 21}
    assert {r["controller"] for r in records} >= {"astar", sel["selected"]}
    scored = json.loads((out / "score_records.json").read_text())["records"]
    assert {r["episode_index"] for r in scored} == {50, 51}
    agg = summary["aggregate"]["score_selected"]["success"]
    assert agg["n"] == 2 and agg["mean_ci"][0] <= agg["mean"] <= agg["mean_ci"][1]
    md = (out / "summary.md").read_text()
    assert "| seed | env steps |" in md and "interval" in md and "IQM" in md
    assert (out / "summary.png").stat().st_size > 10_000
    # run again: both runs are finished, so nothing trains; the summary is rebuilt
    mtime = (out / "seed_0" / "checkpoint.pt").stat().st_mtime_ns
    capsys.readouterr()
    assert sweep_main(args) == 0
    assert "(from 240)" in capsys.readouterr().out
    assert (out / "seed_0" / "checkpoint.pt").stat().st_mtime_ns == mtime
    # the folder belongs to this configuration
    assert sweep_main(args + ["--set", "sac.hidden=64"]) == 2
    assert "another configuration" in capsys.readouterr().err


def test_sweep_resumes_an_interrupted_run_from_its_checkpoint(tmp_path):
    from khalasi_policy.sweep import run_config, train_one

    cfg = run_config(TINY, 3)
    cfg["train"].update(total_env_steps=160, eval_every=10**6)    # no evaluation episodes: resuming is tested
    res = train_one(cfg, str(tmp_path / "run"), "test")
    assert res["resumed_from"] == 0 and res["env_steps"] >= 160
    cfg["train"]["total_env_steps"] = 240                # as if the first call had been stopped at 160
    res = train_one(cfg, str(tmp_path / "run"), "test")
    assert res["resumed_from"] >= 160 and res["env_steps"] >= 240
    assert "resumed from" in (tmp_path / "run" / "train.log").read_text()


def test_sweep_overrides_and_bad_input(tmp_path, capsys):
    from khalasi_policy.sweep import SweepError, apply_overrides, main as sweep_main

    cfg = apply_overrides(TINY, ["train.total_env_steps=60000", "sac.channels=[8, 16]", "env.reward=naive"])
    assert cfg["train"]["total_env_steps"] == 60000 and cfg["sac"]["channels"] == [8, 16]
    assert cfg["env"]["reward"] == "naive" and TINY["train"]["total_env_steps"] == 240     # a copy
    for bad in ("seed=3", "train", "train.total_env_steps.x=1", "=1"):
        with pytest.raises(SweepError):
            apply_overrides(TINY, [bad])
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "never"
    for bad in ("env.max_steps=60", "env.no_such_key=1", "seed=1"):
        assert sweep_main(["--config", str(path), "--seeds", "0", "--out", str(out), "--set", bad]) == 2
        assert not out.exists()
    err = capsys.readouterr().err
    assert "max_steps" in err and "no_such_key" in err and "--seeds" in err
    with pytest.raises(SystemExit) as e:      # scoring episodes overlapping the selection's
        sweep_main(["--config", str(path), "--seeds", "0", "--out", str(out), "--score-first", "21"])
    assert e.value.code == 2 and not out.exists()


def test_aggregate_is_mean_and_iqm_with_bootstrap_intervals():
    from scipy.stats import trim_mean

    from khalasi_policy.sweep import aggregate

    x = [0.1, 0.5, 0.55, 0.6, 0.62, 0.7, 0.9, 0.95]
    a = aggregate(x + [float("nan")], seed=1)
    assert a["n"] == 8
    assert a["mean"] == pytest.approx(np.mean(x))
    assert a["iqm"] == pytest.approx(np.mean(sorted(x)[2:6])) == pytest.approx(trim_mean(x, 0.25))
    for k in ("mean", "iqm"):
        lo, hi = a[f"{k}_ci"]
        assert lo < a[k] < hi and hi - lo < 0.6
    assert aggregate(x, seed=1) == aggregate(x, seed=1)              # seeded
    one = aggregate([0.7])
    assert one["mean"] == one["iqm"] == 0.7 and one["mean_ci"] == [0.7, 0.7]
    assert aggregate([float("nan")])["n"] == 0


def test_paper_run_on_ray_passes_its_evaluation_calls_to_ray(local_ray, monkeypatch, capsys):
    from khalasi_policy.report import run as paper

    seen = {}

    def fake_run_paper(a, repo, run_jobs=None):      # the paper's two evaluation calls go through run_jobs
        seen["records"], _ = run_jobs([("go_to_goal", "quad_gyre", "vertical")], 2, a.seed, a.workers, 1,
                                      trajectories=True, desc="paper: trajectories", max_steps=100)
        seen["backend"] = run_jobs.keywords["backend"]
        return 0

    monkeypatch.setattr(paper, "run_paper", fake_run_paper)
    assert paper.main(["--backend", "ray", "--seed", "4"]) == 0
    local, _ = run_jobs([("go_to_goal", "quad_gyre", "vertical")], 2, 4, 1, 1, trajectories=True, max_steps=100)
    assert seen["backend"] == "ray" and seen["records"] == local
    assert paper.main(["--address", "auto"]) == 2
    assert "--backend ray" in capsys.readouterr().err


@pytest.mark.slow
def test_sweep_trains_seeds_side_by_side_on_the_local_process_pool(tmp_path):
    import torch
    from khalasi_policy.sweep import run_config, train_all

    configs = {s: run_config(TINY, s) for s in (0, 1)}
    for c in configs.values():
        c["train"].update(total_env_steps=80, eval_every=10**6)     # training only: the pool is tested
    done = train_all(configs, tmp_path, "test", "local", workers=2, log=lambda *_: None)
    assert sorted(done) == [0, 1] and all(r["env_steps"] >= 80 for r in done.values())
    a, b = (torch.load(tmp_path / f"seed_{s}" / "checkpoint.pt", weights_only=True)["agent"] for s in (0, 1))
    assert any(not torch.equal(a[k], b[k]) for k in a)
