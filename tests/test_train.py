"""The training command line: config names and paths, the typed train section, and a clean stop on SIGINT."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
import torch
import yaml

from khalasi_policy import train as train_mod
from khalasi_policy.train_config import (SHIPPED_CONFIGS, ConfigError, TrainConfig, config_path, load_config,
                                         require_init_from)

TINY = {"name": "tiny", "seed": 0, "flows": ["double_gyre"],
        "env": {"layout": "vertical", "reward": "khalasi", "grid_size": 8, "extent": 32.0, "max_steps": 60},
        "sac": {"buffer_size": 2000, "batch_size": 32, "hidden": 32},
        "train": {"total_env_steps": 1_000_000, "num_envs": 4, "warmup_steps": 80, "eval_every": 1_000_000,
                  "eval_episodes_per_flow": 1, "checkpoint_every": 1_000_000, "log_every": 40}}


def _write(tmp_path, cfg, name="c.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_every_shipped_config_loads_and_names_resolve_to_the_shipped_files(tmp_path, monkeypatch):
    names = sorted(p.stem for p in SHIPPED_CONFIGS.glob("*.yaml"))
    assert "khalasi_stage1" in names
    for name in names:
        assert config_path(name) == SHIPPED_CONFIGS / f"{name}.yaml"
        cfg = load_config(name)
        assert set(cfg["train"]) == set(TrainConfig().as_dict())
    # in this checkout a shipped config's docs/ checkpoint resolves, whatever the working directory
    monkeypatch.chdir(tmp_path)
    stage2 = load_config("khalasi_stage2")["train"]["init_from"]
    assert os.path.isabs(stage2) and os.path.isfile(stage2)


def test_bad_configs_are_one_line_errors_with_exit_code_2(tmp_path, capsys):
    assert train_mod.main(["--config", "no_such_config"]) == 2
    err = capsys.readouterr().err
    assert "not a shipped config" in err and "khalasi_stage1" in err and err.count("\n") == 1
    bad = dict(TINY, train={**TINY["train"], "critic_warmup_updates": 4})   # a removed fine-tuning option
    assert train_mod.main(["--config", str(_write(tmp_path, bad)), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "unknown keys ['critic_warmup_updates']" in err and err.count("\n") == 1
    bad = dict(TINY, sac={**TINY["sac"], "hiden": 32})
    assert train_mod.main(["--config", str(_write(tmp_path, bad)), "--out", str(tmp_path / "run")]) == 2
    assert "hiden" in capsys.readouterr().err
    bad = dict(TINY, sac={**TINY["sac"], "prior_cruise": 0.35, "residual_floor": 0.0, "shield_speed": 0.4,
                          "shield_clearance": 12.0})       # a chart-aware shield on a chart-blind observation
    assert train_mod.main(["--config", str(_write(tmp_path, bad)), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "needs the chart channel" in err and err.count("\n") == 1
    bad = dict(TINY, train={**TINY["train"], "num_envs": "four"})
    with pytest.raises(ConfigError, match="num_envs must be a number"):
        load_config(_write(tmp_path, bad))
    assert not (tmp_path / "run").exists()                     # nothing started


def test_a_missing_docs_checkpoint_says_where_it_comes_from(tmp_path):
    cfg = load_config(_write(tmp_path, dict(TINY, train={**TINY["train"],
                                                         "init_from": "docs/training/none/checkpoint.pt"})))
    with pytest.raises(ConfigError, match="committed in the source repository"):
        require_init_from(cfg)


@pytest.mark.slow
def test_sigint_saves_a_checkpoint_exits_0_and_resume_goes_on_from_it(tmp_path):
    path = _write(tmp_path, TINY)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "khalasi_policy.train", "--config", str(path), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        progress = out / "progress.csv"
        while time.monotonic() < deadline:     # training, past the warm-up: progress rows are being written
            if progress.exists() and len(progress.read_text().splitlines()) >= 4:
                break
            assert proc.poll() is None, proc.communicate()[0]
            time.sleep(0.2)
        else:
            pytest.fail("no progress within 120 s")
        proc.send_signal(signal.SIGINT)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, text
    assert "stopped by SIGINT" in text and "--resume" in text and "Traceback" not in text
    steps = torch.load(out / "checkpoint.pt", weights_only=True)["env_steps"]
    assert 120 <= steps < TINY["train"]["total_env_steps"]
    assert (out / "last.pt").exists()
    assert train_mod.main(["--config", str(path), "--out", str(out), "--resume",
                           "--total-env-steps", str(steps + 40)]) == 0
    assert torch.load(out / "checkpoint.pt", weights_only=True)["env_steps"] == steps + 40
