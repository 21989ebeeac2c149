"""Batched evaluation of any controller in any flow, on any layout.

``evaluate_controller(controller, flow, layout, episodes, seed)`` runs ``episodes``
episodes at once through :class:`NavigationCore` (one batched GPR and one
batched policy call per step) and returns one record per episode.  Episode i
uses seed ``seed + i`` and episode index i (the grid layout's spawn point), so
two controllers evaluated with the same arguments face the same episodes.
``first_episode=k`` runs episodes k, k+1, ... instead (seed ``seed + k + i``),
so a long evaluation split into chunks (the CLI's worker processes) gives
exactly the records of one call.

A controller is anything with ``act(obs, deterministic=True) -> (B, 2)`` actions
in [-1, 1] (the loaded policy, the baselines).  Controllers that plan on the
true flow may also define ``reset(core, idx)`` and read ``core`` (the A*
baseline and the oracle do).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from khalasi_thrusters import RUNNING, STATUS_NAMES

from .controllers import deadline_kwargs
from .env import EnvConfig, NavigationCore


def evaluate_controller(controller, flow, layout="vertical", episodes: int = 20, seed: int = 0,
             config: EnvConfig = EnvConfig(), trajectories: bool = False, progress=None,
             first_episode: int = 0):
    """Per-episode records: success, status, steps, both energies, path length (+ trajectory)."""
    cfg = replace(config, layout=layout) if isinstance(layout, str) else replace(config, layout=layout)
    # a list of flows puts episode i in flows[i % len(flows)] (e.g. one episode per held-out world)
    core = NavigationCore(list(flow) if isinstance(flow, (list, tuple)) else [flow], episodes, cfg)
    idx = np.arange(episodes)
    first = int(first_episode)
    core.reset(idx, seeds=[seed + first + int(i) for i in idx], episode_index=idx + first)
    if hasattr(controller, "reset"):
        controller.reset(core, idx)
    act_kwargs = deadline_kwargs(controller, cfg.max_steps * cfg.dt)  # time left is of this run's step budget
    active = np.ones(episodes, dtype=bool)
    final = [None] * episodes
    traj = [[(float(core.state.x[i]), float(core.state.y[i]), 0.0, 0.0)] for i in idx] if trajectories else None
    obs = core.observe()
    for _ in range(cfg.max_steps):
        action = np.asarray(controller.act(obs, deterministic=True, **act_kwargs), dtype=np.float64)
        action[~active] = 0.0
        _, status, info = core.step(action)
        if trajectories:
            for i in np.flatnonzero(active):
                traj[i].append((float(core.state.x[i]), float(core.state.y[i]),
                                float(info["thrust"][i, 0]), float(info["thrust"][i, 1])))
        ended = active & (status != RUNNING)
        for i in np.flatnonzero(ended):
            rec = core.episode_record(i)
            rec.update(status=STATUS_NAMES[int(status[i])], success=bool(status[i] == 1), seed=seed + first + int(i),
                       start=[float(v) for v in core.start[i]],
                       goal=[float(v) for v in core.goal[i]], spawn_valid=bool(core.spawn_valid[i]),
                       t0=float(core.t0[i]))
            if trajectories:
                rec["trajectory"] = traj[i]
            final[i] = rec
        active &= ~ended
        if progress is not None:
            progress.update(int(ended.sum()))
        if not active.any():
            break
        obs = core.observe()
    return final


def summarize(records) -> dict:
    """Success rate and energy statistics (successful episodes) of a record list."""
    ok = [r for r in records if r["success"]]
    e = np.array([r["thrust_impulse"] for r in ok]) if ok else np.array([np.nan])
    el = np.array([r["electrical"] for r in ok]) if ok else np.array([np.nan])
    return {"episodes": len(records), "success": len(ok) / max(len(records), 1),
            "thrust_impulse_mean": float(np.mean(e)), "thrust_impulse_std": float(np.std(e)),
            "electrical_mean": float(np.mean(el)), "electrical_std": float(np.std(el)),
            "steps_mean": float(np.mean([r["steps"] for r in ok])) if ok else float("nan"),
            "statuses": {s: sum(r["status"] == s for r in records) for s in sorted({r["status"] for r in records})}}
