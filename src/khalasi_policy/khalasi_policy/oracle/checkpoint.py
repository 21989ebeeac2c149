"""Resumable oracle solves: what a checkpoint must match, and saving / loading one atomically."""
from __future__ import annotations

import json
import os
import warnings
from dataclasses import asdict
from pathlib import Path

import torch


def problem_key(flow, goal, t0, horizon, cfg, params, goal_radius) -> str:
    """What a checkpoint of :func:`solve_oracle` must match: the flow, the episode and the discretisation."""
    flow_id = {"type": type(flow).__name__, "bounds": [float(b) for b in flow.bounds],
               "params": getattr(flow, "params", None), "cache": str(getattr(flow, "cache_path", ""))}
    return json.dumps({"flow": flow_id, "goal": [float(g) for g in goal], "t0": float(t0),
                       "horizon": float(horizon), "config": asdict(cfg), "params": asdict(params),
                       "goal_radius": float(goal_radius)}, sort_keys=True, default=str)


def save_checkpoint(path: Path, state: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)                                # never a half-written checkpoint


def load_checkpoint(path: Path, problem: str, shape) -> dict | None:
    """The saved sweep state at ``path`` if it is this problem's, else None (a foreign or broken file is ignored)."""
    if not path.exists():
        return None
    try:
        state = torch.load(path, weights_only=True)
        ok = (state["problem"] == problem and tuple(state["V"].shape) == tuple(shape)
              and 0 < int(state["m"]) and torch.isfinite(state["V"]).all())
    except Exception as e:                              # noqa: BLE001 - any unreadable file is just not resumed
        warnings.warn(f"{path}: not a readable oracle checkpoint ({e}); solving from the deadline", stacklevel=2)
        return None
    if not ok:
        warnings.warn(f"{path}: a checkpoint of another oracle problem; solving from the deadline", stacklevel=2)
        return None
    return {"m": int(state["m"]), "V": state["V"], "seconds": float(state["seconds"])}
