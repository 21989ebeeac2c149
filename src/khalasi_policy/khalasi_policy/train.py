"""Train the CNN + SAC navigation policy on the cylinder wakes in parallel.

    python -m khalasi_policy.train --config khalasi_stage1 --out runs/khalasi_stage1 [--resume]

``--config`` takes a shipped config's name (``khalasi_policy/configs/``) or a
path; the file's format and the ``train:`` fields are in
:mod:`khalasi_policy.train_config` (unknown keys are refused).

The three flows are stepped together in one :class:`VectorNavigationEnv`
(slot i in flow i % 3), the paper's parallel training.  The first
``warmup_steps`` env steps act with the go-to-goal controller plus noise on
half the slots and uniformly at random on the rest (a cheap demonstration
prefill: arriving is rare under random actions).  After that the stochastic
policy acts and ``updates_per_vector_step`` SAC updates follow each vector
step.  Every ``eval_every`` env steps the deterministic policy runs the fixed
evaluation episodes (seeds 10_000 + i per flow, vertical layout); the snapshot
with the best (success, -energy) is kept as ``best.pt`` (and with
``train.keep_eval_snapshots: true`` every evaluated policy, in ``snapshots/``).  Scalars go to
``progress.csv`` and ``eval.csv``; ``checkpoint.pt`` (networks, optimisers,
counters; not the replay buffer) is written every ``checkpoint_every`` steps
and ``--resume`` continues from it (the buffer refills with the current policy).
``train.init_from: PATH`` starts from another run's ``checkpoint.pt`` instead
(networks and optimisers; counters from zero, no warm-up); when this run's
observation is wider (``env.observation: {chart, time_left}``) the loaded
weights are widened with zeros for the new inputs (``sac.widen_state_dict``)
and the optimisers start fresh.

An optional top-level ``family:`` section adds the procedural training worlds
(``khalasi_flow_sim.family``): ``slots`` of the ``num_envs`` slots draw a world
per episode from ``family:SEED`` for SEED in ``train_seeds: [first, end)``, on
``layout`` (default random); the other slots run ``flows`` on ``env.layout``.
``calm_slots`` of those family slots draw the same seeds' calm worlds
(``family:SEED:calm``: a peak of 0-0.3 m/s, some exactly still) instead, and
``wake_slots`` of them draw lattice-Boltzmann wakes behind random islands
(``wake:SEED`` for SEED in ``wake_seeds: [first, end)``; build them ahead with
``python -m khalasi_flow_sim.wake_family``), and ``cells_slots`` of them the same
seeds' cells worlds (``family:SEED:cells``: closed circulation cells a boat can ride).
The evaluation then also flies one episode in each of ``eval_worlds`` held-out
worlds (seeds from ``family.VALIDATION_SEED0``), of ``eval_calm`` held-out
calm worlds (from ``CALM_EVAL_SEED0``), of ``eval_cells`` held-out cells worlds
(from ``CELLS_EVAL_SEED0``) and of ``eval_wakes`` held-out wakes (from
``wake_family.VALIDATION_SEED0``), and the snapshot key is the success over all
evaluation episodes together.

Ctrl-C (SIGINT) or SIGTERM stops the run cleanly: the current step finishes,
``checkpoint.pt`` and ``last.pt`` are written, the command that resumes is
printed and the exit code is 0 (a second Ctrl-C aborts at once).
"""
from __future__ import annotations

import argparse
import csv
import os
import shlex
import signal
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
import yaml
from tqdm import tqdm

from khalasi_flow_sim import make_flow
from khalasi_flow_sim.family import VALIDATION_SEED0, FamilyFlow
from khalasi_flow_sim.wake_family import VALIDATION_SEED0 as WAKE_VALIDATION_SEED0
from khalasi_gpr import GPRConfig

from .controllers import GoToGoalController
from .env import EnvConfig, VectorNavigationEnv
from .evaluation import evaluate_controller, summarize
from .policy import Policy, apply_prior, save_policy
from .reward import TERMS
from .observation import ObservationConfig, chart_channel
from .sac import SAC, ReplayBuffer, SACConfig, widen_state_dict
from .train_config import ConfigError, TrainConfig, load_config, require_init_from

#: The ``train:`` defaults as a dict (the fields of :class:`~khalasi_policy.train_config.TrainConfig`).
DEFAULT_TRAIN = TrainConfig().as_dict()


def env_config_from(cfg: dict) -> EnvConfig:
    e = dict(cfg["env"])
    gpr = GPRConfig(grid_size=int(e.pop("grid_size", 16)), extent=float(e.pop("extent", 64.0)),
                    t_limit=int(e.pop("t_limit", 55)))
    obs = ObservationConfig(**e.pop("observation", {}))
    return replace(EnvConfig(), gpr=gpr, observation=obs, **e)


def sac_config_from(cfg: dict, env_cfg: EnvConfig) -> SACConfig:
    s = dict(cfg["sac"])
    if "channels" in s:
        s["channels"] = tuple(s["channels"])
    return SACConfig(grid_size=env_cfg.gpr.grid_size, grid_channels=env_cfg.observation.grid_channels,
                     state_dim=env_cfg.observation.state_dim, **s)


FAMILY_KEYS = {"train_seeds", "slots", "layout", "eval_worlds", "calm_slots", "eval_calm", "wake_slots",
               "wake_seeds", "eval_wakes", "cells_slots", "eval_cells"}

#: Held-out calm worlds start here (their geometry differs from the plain held-out worlds').
CALM_EVAL_SEED0 = VALIDATION_SEED0 + 500_000
#: Held-out cells worlds start here (past the calm ones; stages 23's screens and diagnoses use 2,950,000 on).
CELLS_EVAL_SEED0 = VALIDATION_SEED0 + 600_000


def training_worlds(cfg: dict, num_envs: int):
    """(names, flows, layouts, pools, eval_worlds) of a config: the named flows plus its ``family:`` worlds.

    ``eval_worlds`` maps an evaluation group ("family", "calm", "wake", "cells") to its held-out worlds.
    """
    names = list(cfg["flows"])
    flows = [make_flow(n) for n in names]
    fam = cfg.get("family")
    if not fam:
        return names, flows, None, None, {}
    unknown = set(fam) - FAMILY_KEYS
    if unknown:
        raise ValueError(f"family: unknown keys {sorted(unknown)}; expected {sorted(FAMILY_KEYS)}")
    first, end = (int(v) for v in fam["train_seeds"])
    if not 0 <= first < end <= VALIDATION_SEED0:
        raise ValueError(f"family.train_seeds must satisfy 0 <= first < end <= {VALIDATION_SEED0}, got {[first, end]}")
    slots = int(fam["slots"])
    if not 0 < slots < num_envs:
        raise ValueError(f"family.slots must be in 1..{num_envs - 1} (num_envs {num_envs}), got {slots}")
    calm_slots = int(fam.get("calm_slots", 0))
    wake_slots = int(fam.get("wake_slots", 0))
    cells_slots = int(fam.get("cells_slots", 0))
    if not 0 <= calm_slots <= slots:
        raise ValueError(f"family.calm_slots must be in 0..slots ({slots}), got {calm_slots}")
    if not 0 <= wake_slots <= slots - calm_slots:
        raise ValueError(f"family.wake_slots must be in 0..slots - calm_slots ({slots - calm_slots}), got {wake_slots}")
    if not 0 <= cells_slots <= slots - calm_slots - wake_slots:
        raise ValueError(f"family.cells_slots must be in 0..slots - calm_slots - wake_slots "
                         f"({slots - calm_slots - wake_slots}), got {cells_slots}")
    wake_first, wake_end = (int(v) for v in fam.get("wake_seeds", (0, 0)))
    if wake_slots and not 0 <= wake_first < wake_end <= WAKE_VALIDATION_SEED0:
        raise ValueError(f"family.wake_seeds must satisfy 0 <= first < end <= {WAKE_VALIDATION_SEED0} when "
                         f"wake_slots > 0, got {[wake_first, wake_end]}")
    seeds = range(first, end)
    worlds = [FamilyFlow(s) for s in seeds] if slots > calm_slots + wake_slots + cells_slots else []
    calm = [FamilyFlow(s, calm=True) for s in seeds] if calm_slots else []
    wakes = [make_flow(f"wake:{s}") for s in range(wake_first, wake_end)] if wake_slots else []
    cells = [FamilyFlow(s, cells=True) for s in seeds] if cells_slots else []
    layout = fam.get("layout", "random")
    layouts = [None] * len(flows) + [layout] * (len(worlds) + len(calm) + len(wakes) + len(cells))
    n_named = num_envs - slots
    start = len(flows)
    plain_idx, calm_idx, wake_idx, cells_idx = [], [], [], []
    for idx, group in ((plain_idx, worlds), (calm_idx, calm), (wake_idx, wakes), (cells_idx, cells)):
        idx.extend(range(start, start + len(group)))
        start += len(group)
    pools = ([[i % len(flows)] for i in range(n_named)]
             + [plain_idx] * (slots - calm_slots - wake_slots - cells_slots)
             + [calm_idx] * calm_slots + [wake_idx] * wake_slots + [cells_idx] * cells_slots)
    evals = {"family": [FamilyFlow(VALIDATION_SEED0 + i) for i in range(int(fam.get("eval_worlds", 0)))],
             "calm": [FamilyFlow(CALM_EVAL_SEED0 + i, calm=True) for i in range(int(fam.get("eval_calm", 0)))],
             "wake": [make_flow(f"wake:{WAKE_VALIDATION_SEED0 + i}") for i in range(int(fam.get("eval_wakes", 0)))],
             "cells": [FamilyFlow(CELLS_EVAL_SEED0 + i, cells=True) for i in range(int(fam.get("eval_cells", 0)))]}
    return names, flows + worlds + calm + wakes + cells, layouts, pools, {k: v for k, v in evals.items() if v}


def run_eval(agent_policy, flows, env_cfg, episodes, seed=10_000, worlds=None, worlds_layout="random"):
    """Per-flow summaries (vertical) plus one episode in each held-out world of each group in ``worlds``."""
    out = {}
    for name, flow in flows.items():
        out[name] = summarize(evaluate_controller(agent_policy, flow, "vertical", episodes, seed, env_cfg))
    for group, held_out in (worlds or {}).items():
        out[group] = summarize(evaluate_controller(agent_policy, list(held_out), worlds_layout, len(held_out), seed,
                                                   env_cfg))
    return out


def train(cfg: dict, out: Path, resume: bool = False, command: str = ""):
    tc = cfg["train"]
    torch.set_num_threads(int(tc["threads"]))
    seed = int(cfg.get("seed", 0))
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    env_cfg = env_config_from(cfg)
    sac_cfg = sac_config_from(cfg, env_cfg)
    names, all_flows, layouts, pools, eval_worlds = training_worlds(cfg, int(tc["num_envs"]))
    flows = dict(zip(names, all_flows))
    venv = VectorNavigationEnv(all_flows, int(tc["num_envs"]), env_cfg, seed=seed, layouts=layouts, pools=pools)
    worlds_layout = (cfg.get("family") or {}).get("layout", "random")
    agent = SAC(sac_cfg)
    buffer = ReplayBuffer(sac_cfg, seed=seed)
    env_steps, updates, best_key = 0, 0, None
    ckpt = out / "checkpoint.pt"
    if resume and ckpt.exists():
        state = torch.load(ckpt, weights_only=True)
        agent.load_state_dict(state["agent"])
        for k in ("q_opt", "pi_opt", "a_opt"):
            getattr(agent, k).load_state_dict(state[k])
        _use_config_lr(agent, sac_cfg)
        env_steps, updates = int(state["env_steps"]), int(state["updates"])
        best_key = tuple(state["best_key"]) if state.get("best_key") else None
        print(f"resumed from {ckpt} at {env_steps} env steps", flush=True)
    elif tc.get("init_from"):
        # Curriculum: start from another run's networks and optimisers (e.g. the
        # naive policy, which has learned to arrive) and go on under this reward.
        state = torch.load(tc["init_from"], weights_only=True)
        weights, widened = widen_state_dict(state["agent"], agent)
        agent.load_state_dict(weights)
        if widened:
            print("observation wider than the loaded run's: new inputs start at zero weight, "
                  "optimisers start fresh", flush=True)
        else:
            for k in ("q_opt", "pi_opt", "a_opt"):
                getattr(agent, k).load_state_dict(state[k])
        _use_config_lr(agent, sac_cfg)
        print(f"initialised from {tc['init_from']} ({state['env_steps']} env steps there)", flush=True)
    (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    (out / "command.txt").write_text(command + "\n")
    meta = {"name": cfg["name"], "env": cfg["env"], "flows": cfg["flows"], "command": command,
            "init_from": tc.get("init_from")}

    def make_policy():
        return Policy(agent, sac_cfg, env_cfg, meta)

    prog_f = open(out / "progress.csv", "a", newline="")
    prog = csv.writer(prog_f)
    if prog_f.tell() == 0:
        prog.writerow(["env_steps", "updates", "wall_s", "episodes", "success", "return", "thrust_impulse",
                       "q_loss", "alpha", "entropy"] + [f"term_{k}" for k in TERMS])
    eval_f = open(out / "eval.csv", "a", newline="")
    evw = csv.writer(eval_f)
    if eval_f.tell() == 0:
        evw.writerow(["env_steps", "updates", "flow", "success", "thrust_impulse_mean", "electrical_mean",
                      "steps_mean"])

    guide = GoToGoalController(cruise=0.3)
    obs = venv.reset()
    n = venv.num_envs
    recent, stats = [], {}
    t_start = time.time()
    next_eval = (env_steps // tc["eval_every"] + 1) * tc["eval_every"]
    next_ckpt = (env_steps // tc["checkpoint_every"] + 1) * tc["checkpoint_every"]
    next_log = env_steps + tc["log_every"]
    bar = tqdm(total=tc["total_env_steps"], initial=env_steps, desc=cfg["name"], unit="step", mininterval=5,
               file=sys.stdout)
    stop = _StopRequest()
    while env_steps < tc["total_env_steps"] and not stop.signal:
        if tc["max_wall_minutes"] and time.time() - t_start > 60 * tc["max_wall_minutes"]:
            print("wall-clock budget reached", flush=True)
            break
        if env_steps < tc["warmup_steps"] and not resume and not tc.get("init_from"):
            if sac_cfg.prior_cruise:
                # residual policy: the prior already arrives; explore corrections around it
                action = np.clip(rng.normal(0, 0.3, (n, 2)), -1, 1).astype(np.float32)
            else:
                action = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
                half = n // 2
                g = guide.act({"state": obs["state"][:half]})
                action[:half] = np.clip(g + rng.normal(0, 0.3, g.shape), -1, 1)
        else:
            with torch.no_grad():
                action = agent.act(torch.from_numpy(obs["grid"]), torch.from_numpy(obs["state"])).numpy()
        # the buffer keeps the actor's own output (the residual); the env gets the action
        executed = apply_prior(action, obs["state"], sac_cfg, flow_scale=env_cfg.observation.flow_scale,
                               chart=chart_channel(obs["grid"]), cell_size=env_cfg.gpr.resolution,
                               distance_scale=env_cfg.observation.distance_scale,
                               deadline_s=env_cfg.max_steps * env_cfg.dt, max_speed=env_cfg.vessel.max_speed,
                               route_remaining=obs.get("route_remaining"))
        next_obs, reward, terminated, truncated, infos = venv.step(executed)
        real_next = {k: v.copy() for k, v in next_obs.items()}
        if "done_idx" in infos:
            for k in real_next:
                real_next[k][infos["done_idx"]] = infos["final_obs"][k]
            recent.extend(infos["episodes"])
        buffer.add(obs, action, reward, real_next, terminated.astype(np.float32))
        obs = next_obs
        env_steps += n
        bar.update(n)
        if env_steps >= tc["warmup_steps"] and buffer.size >= sac_cfg.batch_size:
            for _ in range(int(tc["updates_per_vector_step"])):
                stats = agent.update(buffer.sample(sac_cfg.batch_size))
                updates += 1
        if env_steps >= next_log and recent:
            last = recent[-50:]
            row = [env_steps, updates, round(time.time() - t_start, 1), len(recent),
                   np.mean([e["status"] == "reached" for e in last]), np.mean([e["return"] for e in last]),
                   np.mean([e["thrust_impulse"] for e in last]), stats.get("q_loss", np.nan),
                   stats.get("alpha", np.nan), stats.get("entropy", np.nan)]
            row += [np.mean([e["reward_terms"][k] for e in last]) for k in TERMS]
            prog.writerow([round(float(v), 4) if isinstance(v, (float, np.floating)) else v for v in row])
            prog_f.flush()
            bar.set_postfix(success=f"{row[4]:.2f}", ret=f"{row[5]:.0f}", alpha=f"{row[8]:.3f}")
            next_log = env_steps + tc["log_every"]
        if env_steps >= next_eval:
            agent.eval()
            res = run_eval(make_policy(), flows, env_cfg, int(tc["eval_episodes_per_flow"]), worlds=eval_worlds,
                           worlds_layout=worlds_layout)
            agent.train()
            for name, r in res.items():
                evw.writerow([env_steps, updates, name, r["success"], r["thrust_impulse_mean"],
                              r["electrical_mean"], r["steps_mean"]])
            eval_f.flush()
            # success over all evaluation episodes together (each flow's and the held-out worlds')
            episodes = sum(r["episodes"] for r in res.values())
            succ = float(sum(r["success"] * r["episodes"] for r in res.values()) / episodes)
            energies = np.array([r["thrust_impulse_mean"] for r in res.values()], dtype=float)
            energy = float(np.nanmean(energies)) if np.isfinite(energies).any() else float("nan")
            key = (round(succ, 3), -energy if np.isfinite(energy) else -1e9)
            print(f"\n[eval @ {env_steps}] success {succ:.2f} energy {energy:.0f} "
                  + " ".join(f"{k}:{v['success']:.2f}" for k, v in res.items()), flush=True)
            if best_key is None or key > best_key:
                best_key = key
                save_policy(make_policy(), out / "best.pt", extra={"env_steps": env_steps, "eval_success": succ,
                                                                   "eval_thrust_impulse": energy})
            if tc.get("keep_eval_snapshots"):
                # Every evaluated policy, so a later, larger evaluation can choose among
                # them (the 10-episode eval is too noisy to pick one on its own).
                (out / "snapshots").mkdir(exist_ok=True)
                save_policy(make_policy(), out / "snapshots" / f"policy_{env_steps:08d}.pt",
                            extra={"env_steps": env_steps, "eval_success": succ, "eval_thrust_impulse": energy})
            next_eval += tc["eval_every"]
        if env_steps >= next_ckpt:
            _checkpoint(agent, ckpt, env_steps, updates, best_key)
            save_policy(make_policy(), out / "last.pt", extra={"env_steps": env_steps})
            next_ckpt += tc["checkpoint_every"]
    bar.close()
    _checkpoint(agent, ckpt, env_steps, updates, best_key)
    save_policy(make_policy(), out / "last.pt", extra={"env_steps": env_steps})
    prog_f.close()
    eval_f.close()
    stop.restore()
    if stop.signal:
        again = command if " --resume" in command else command + " --resume"
        print(f"\nstopped by {stop.signal} at {env_steps} env steps; checkpoint saved in {ckpt}. Resume with:\n"
              f"  {again}", flush=True)
    return out


class _StopRequest:
    """SIGINT / SIGTERM set :attr:`signal` (the loop then stops after its step); a second signal acts at once."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signal: str | None = None
        self._saved = {}
        if threading.current_thread() is threading.main_thread():   # handlers can only be set there
            for sig in self.SIGNALS:
                self._saved[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        self.signal = signal.Signals(signum).name
        self.restore()                          # the next signal gets the default reaction

    def restore(self):
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)
        self._saved = {}


def _use_config_lr(agent: SAC, sac_cfg: SACConfig) -> None:
    """Set every optimiser's learning rate to the config's (a loaded Adam state brings its own lr)."""
    for k in ("q_opt", "pi_opt", "a_opt"):
        for group in getattr(agent, k).param_groups:
            group["lr"] = float(sac_cfg.lr)


def _checkpoint(agent, path, env_steps, updates, best_key):
    tmp = Path(str(path) + ".tmp")
    torch.save({"agent": agent.state_dict(), "q_opt": agent.q_opt.state_dict(), "pi_opt": agent.pi_opt.state_dict(),
                "a_opt": agent.a_opt.state_dict(), "env_steps": env_steps, "updates": updates,
                "best_key": list(best_key) if best_key else None}, tmp)
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", required=True, help="a shipped config's name (e.g. khalasi_stage1) or a YAML path")
    ap.add_argument("--out", default=None, help="run folder (default runs/<name>)")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--total-env-steps", type=int, default=None)
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.config)
        if args.total_env_steps:
            cfg["train"]["total_env_steps"] = args.total_env_steps
        out = Path(args.out or f"runs/{cfg['name']}")
        if not (args.resume and (out / "checkpoint.pt").exists()):
            require_init_from(cfg)
        sac_config_from(cfg, env_config_from(cfg))      # the env and sac sections refuse unknown keys
    except (ConfigError, TypeError, ValueError) as e:
        print(f"khalasi_policy.train: {e}", file=sys.stderr)
        return 2
    command = "python -m khalasi_policy.train " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    train(cfg, out, args.resume, command)
    return 0


if __name__ == "__main__":
    sys.exit(main())
