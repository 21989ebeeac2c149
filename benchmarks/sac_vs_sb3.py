"""Our compact SAC against Stable-Baselines3's SAC on the same env (issue 6, section 3).

    pip install -e '.[bench]'        # stable-baselines3==2.9.2
    python benchmarks/sac_vs_sb3.py [--seconds 20] [--steps 20000] [--warmup 4800] [--skip-train]

Three measurements, torch and BLAS pinned to ``--threads`` (default 1), the
shipped config (``configs/khalasi.yaml``: batch 256, MLPs 256-256, CNN 16-32
channels -> 64 features) and the single-cylinder wake:

1. **SAC updates/s** at batch 256 on a filled buffer: ``SAC.update`` (ours) vs
   SB3's ``model.train(gradient_steps=k, batch_size=256)`` with
   ``MultiInputPolicy``, ``net_arch=[256, 256]`` and :class:`GridStateExtractor`
   (our :class:`~khalasi_policy.sac.GridEncoder` on the grid, concatenated with
   the state vector; SB3's NatureCNN does not take 16 x 16).  SB3 is timed both
   with its SAC default ``share_features_extractor=False`` (actor and critic each
   own a CNN, and the critic target a third) and with ``True`` (one CNN, which
   SB3 then trains by the *actor* loss only; ours is one CNN trained by the
   *critic* loss, the actor seeing detached features - SB3 has no such option).
2. **env steps/s**: SB3's ``DummyVecEnv`` of 12 Monitor-wrapped :class:`NavigationEnv` (one
   GPR each) vs our :class:`VectorNavigationEnv` (one batched GPR), random actions.
3. **return at equal env steps**: both train ``--steps`` env steps with 12 envs
   and 2 updates per vector step, from the same warm-up transitions (train.py's:
   go-to-goal + noise on half the slots, uniform on the rest, ``--warmup`` steps;
   ours collects them itself, SB3's buffer is prefilled with the identical
   transitions and it learns with ``learning_starts=0``), then both run
   deterministically on the same fixed evaluation episodes
   (:func:`khalasi_policy.evaluation.evaluate_controller`, seeds 10000 + i).

Timed measurements alternate between the contenders in short chunks, so that
a busy machine slows them alike; both wall-clock and process CPU time are
reported (CPU time is the steadier number on a shared machine).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

CFG_DIR = Path(__file__).resolve().parents[1] / "src/khalasi_policy/khalasi_policy/configs"


# ---------------------------------------------------------------------------------------------
# SB3 pieces
# ---------------------------------------------------------------------------------------------
def sb3_parts():
    """Import SB3 lazily (optional extra) and build the classes that need its base types."""
    try:
        import stable_baselines3  # noqa: F401 - only whether the optional extra is installed
    except ImportError as exc:  # clear message instead of a traceback deep in the script
        raise SystemExit("stable-baselines3 is not installed: pip install -e '.[bench]'") from exc
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    from khalasi_policy.sac import GridEncoder, SACConfig

    class GridStateExtractor(BaseFeaturesExtractor):
        """Our GridEncoder on obs["grid"], concatenated with obs["state"] (as our actor/critic see it)."""

        def __init__(self, observation_space, sac_config: dict):
            cfg = SACConfig.from_dict(sac_config)
            super().__init__(observation_space, cfg.feature_dim + cfg.state_dim)
            self.encoder = GridEncoder(cfg)

        def forward(self, obs):
            return torch.cat([self.encoder(obs["grid"]), obs["state"]], -1)

    class TqdmCallback(BaseCallback):
        def __init__(self, total, desc):
            super().__init__()
            self.total, self.desc, self.bar = total, desc, None

        def _on_training_start(self):
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, desc=self.desc, unit="step", mininterval=5, file=sys.stdout)

        def _on_step(self):
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self):
            self.bar.close()

    return GridStateExtractor, TqdmCallback


def make_sb3(env, sac_cfg, shared: bool, buffer_size: int, seed: int):
    from stable_baselines3 import SAC as SB3SAC
    from stable_baselines3.common.logger import Logger

    GridStateExtractor, _ = sb3_parts()
    policy_kwargs = dict(features_extractor_class=GridStateExtractor,
                         features_extractor_kwargs=dict(sac_config=sac_cfg.as_dict()),
                         net_arch=[sac_cfg.hidden, sac_cfg.hidden], share_features_extractor=shared)
    model = SB3SAC("MultiInputPolicy", env, learning_rate=sac_cfg.lr, buffer_size=buffer_size, learning_starts=0,
                   batch_size=sac_cfg.batch_size, tau=sac_cfg.tau, gamma=sac_cfg.gamma, train_freq=1,
                   gradient_steps=2, ent_coef=f"auto_{sac_cfg.init_alpha}", policy_kwargs=policy_kwargs,
                   seed=seed, device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def sb3_vec_env(flow, env_cfg, n: int):
    """SB3's standard vector env: ``DummyVecEnv`` of ``n`` Monitor-wrapped :class:`NavigationEnv` (one GPR each).

    Monitor replaces our ``info["episode"]`` record by SB3's ``{"r", "l", "t"}``,
    which SB3's episode logging expects.
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from khalasi_policy.env import NavigationEnv

    return DummyVecEnv([lambda: Monitor(NavigationEnv(flow, env_cfg)) for _ in range(n)])


class SB3Controller:
    """``act(obs, deterministic)`` for :func:`~khalasi_policy.evaluation.evaluate_controller` over an SB3 model."""

    name = "sb3_sac"

    def __init__(self, model):
        self.model = model

    def act(self, obs, deterministic: bool = True):
        action, _ = self.model.predict({k: np.asarray(v, np.float32) for k, v in obs.items()},
                                       deterministic=deterministic)
        return action


# ---------------------------------------------------------------------------------------------
# measurements
# ---------------------------------------------------------------------------------------------
class Clock:
    """Accumulates wall and process CPU time over many short chunks."""

    def __init__(self):
        self.wall = self.cpu = 0.0
        self.count = 0

    def time(self, fn, count):
        w, c = time.perf_counter(), time.process_time()
        fn()
        self.wall += time.perf_counter() - w
        self.cpu += time.process_time() - c
        self.count += count

    def rates(self):
        return self.count / max(self.wall, 1e-9), self.count / max(self.cpu, 1e-9)


def alternate(contenders: dict, seconds: float, chunk: int):
    """Run each contender's ``fn(chunk)`` in turn until each has used ``seconds`` of wall time."""
    clocks = {k: Clock() for k in contenders}
    for fn, _ in contenders.values():   # one untimed chunk each (allocations, caches)
        fn(max(1, chunk // 4))
    while min(c.wall for c in clocks.values()) < seconds:
        for name, (fn, per_call) in contenders.items():
            clocks[name].time(lambda fn=fn: fn(chunk), chunk * per_call)
    return {k: c.rates() for k, c in clocks.items()}


def bench_updates(sac_cfg, env_one, seconds, chunk, seed):
    import torch

    from khalasi_policy.sac import SAC, ReplayBuffer

    n = 4 * sac_cfg.batch_size
    rng = np.random.default_rng(seed)
    N = sac_cfg.grid_size
    data = dict(grid=rng.normal(size=(n, sac_cfg.grid_channels, N, N)).astype(np.float32),
                state=rng.normal(size=(n, sac_cfg.state_dim)).astype(np.float32),
                grid2=rng.normal(size=(n, sac_cfg.grid_channels, N, N)).astype(np.float32),
                state2=rng.normal(size=(n, sac_cfg.state_dim)).astype(np.float32),
                action=rng.uniform(-1, 1, (n, sac_cfg.action_dim)).astype(np.float32),
                reward=rng.normal(size=n).astype(np.float32), done=(rng.random(n) < 0.01).astype(np.float32))

    torch.manual_seed(seed)
    ours = SAC(replace(sac_cfg))
    buf = ReplayBuffer(replace(sac_cfg, buffer_size=n), seed=seed)
    buf.add({"grid": data["grid"], "state": data["state"]}, data["action"], data["reward"],
            {"grid": data["grid2"], "state": data["state2"]}, data["done"])

    def ours_fn(k):
        for _ in range(k):
            ours.update(buf.sample(sac_cfg.batch_size))

    def sb3_model(shared):
        m = make_sb3(env_one, sac_cfg, shared, n, seed)
        rb = m.replay_buffer
        rb.observations["grid"][:, 0] = data["grid"]
        rb.observations["state"][:, 0] = data["state"]
        rb.next_observations["grid"][:, 0] = data["grid2"]
        rb.next_observations["state"][:, 0] = data["state2"]
        rb.actions[:, 0] = data["action"]
        rb.rewards[:, 0] = data["reward"]
        rb.dones[:, 0] = data["done"]
        rb.pos, rb.full = 0, True
        return m

    sep, shr = sb3_model(False), sb3_model(True)
    params = {"ours": sum(p.numel() for p in ours.parameters()),   # targets included (submodules), as in SB3
              "sb3_separate": sum(p.numel() for p in sep.policy.parameters()),
              "sb3_shared": sum(p.numel() for p in shr.policy.parameters())}
    res = alternate({"ours": (ours_fn, 1),
                     "sb3_separate": (lambda k: sep.train(gradient_steps=k, batch_size=sac_cfg.batch_size), 1),
                     "sb3_shared": (lambda k: shr.train(gradient_steps=k, batch_size=sac_cfg.batch_size), 1)},
                    seconds, chunk)
    return res, params


def bench_env(flow, env_cfg, n, seconds, chunk, seed):
    from khalasi_policy.env import VectorNavigationEnv

    ours = VectorNavigationEnv([flow], n, env_cfg, seed=seed)
    ours.reset()
    dummy = sb3_vec_env(flow, env_cfg, n)
    dummy.seed(seed)
    dummy.reset()
    rng = np.random.default_rng(seed)

    def step_ours(k):
        for _ in range(k):
            ours.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32))

    def step_dummy(k):
        for _ in range(k):
            dummy.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32))

    return alternate({"ours": (step_ours, n), "sb3_dummyvec": (step_dummy, n)}, seconds, chunk)


def warmup_transitions(flow, env_cfg, n, warmup, seed):
    """Yield train.py's warm-up transitions exactly (same env seed, same generator, same controller)."""
    from khalasi_policy.controllers import GoToGoalController
    from khalasi_policy.env import VectorNavigationEnv

    venv = VectorNavigationEnv([flow], n, env_cfg, seed=seed)
    rng = np.random.default_rng(seed)
    guide = GoToGoalController(cruise=0.3)
    obs = venv.reset()
    steps = 0
    while steps < warmup:
        action = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        half = n // 2
        g = guide.act({"state": obs["state"][:half]})
        action[:half] = np.clip(g + rng.normal(0, 0.3, g.shape), -1, 1)
        next_obs, reward, terminated, _, infos = venv.step(action)
        real_next = {k: v.copy() for k, v in next_obs.items()}
        if "done_idx" in infos:
            for k in real_next:
                real_next[k][infos["done_idx"]] = infos["final_obs"][k]
        yield obs, real_next, action, reward, terminated
        obs = next_obs
        steps += n


def train_ours(cfg, steps, out):
    from khalasi_policy.policy import load_policy
    from khalasi_policy.train import train

    cfg = {**cfg, "train": {**cfg["train"], "total_env_steps": steps, "eval_every": 10 * steps,
                            "checkpoint_every": 10 * steps, "max_wall_minutes": 0}}
    w, c = time.perf_counter(), time.process_time()
    train(cfg, out, command="benchmarks/sac_vs_sb3.py")
    return load_policy(out / "last.pt"), time.perf_counter() - w, time.process_time() - c


def train_sb3(cfg, env_cfg, sac_cfg, flow, steps, shared, seed):
    import torch

    _, TqdmCallback = sb3_parts()
    tc = cfg["train"]
    n, warmup = int(tc["num_envs"]), int(tc["warmup_steps"])
    torch.manual_seed(seed)
    env = sb3_vec_env(flow, env_cfg, n)
    model = make_sb3(env, sac_cfg, shared, steps + 2 * n, seed)
    model.gradient_steps = int(tc["updates_per_vector_step"])
    w, c = time.perf_counter(), time.process_time()
    done_steps = 0
    for obs, nxt, action, reward, terminated in warmup_transitions(flow, env_cfg, n, warmup, seed):
        model.replay_buffer.add(obs, nxt, action, reward, terminated, [{} for _ in range(n)])
        done_steps += n
    remaining = steps - done_steps
    if remaining > 0:
        model.learn(remaining, callback=TqdmCallback(remaining, f"sb3 {'shared' if shared else 'separate'}"))
    return SB3Controller(model), time.perf_counter() - w, time.process_time() - c


def eval_summary(controller, flow, env_cfg, episodes, seed):
    from khalasi_policy.evaluation import evaluate_controller, summarize

    recs = evaluate_controller(controller, flow, "vertical", episodes, seed, env_cfg)
    s = summarize(recs)
    s["return_mean"] = float(np.mean([r["return"] for r in recs]))
    return s


# ---------------------------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="khalasi", help="a config name in khalasi_policy/configs")
    ap.add_argument("--flow", default="single_cylinder")
    ap.add_argument("--seconds", type=float, default=20.0, help="wall seconds per contender per rate measurement")
    ap.add_argument("--steps", type=int, default=20_000, help="env steps each agent trains for in part 3")
    ap.add_argument("--warmup", type=int, default=4_800, help="warm-up env steps within --steps")
    ap.add_argument("--sb3-share", choices=["shared", "separate", "both"], default="shared",
                    help="SB3 feature-extractor setting(s) trained in part 3")
    ap.add_argument("--episodes", type=int, default=10, help="fixed evaluation episodes (seeds 10000 + i)")
    ap.add_argument("--eval-seed", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--chunk", type=int, default=10, help="updates / vector steps per timed chunk")
    ap.add_argument("--skip-rates", action="store_true", help="skip parts 1 and 2")
    ap.add_argument("--skip-train", action="store_true", help="skip part 3")
    args = ap.parse_args(argv)
    if args.steps <= args.warmup and not args.skip_train:
        ap.error("--steps must exceed --warmup")
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    import stable_baselines3
    import torch
    from threadpoolctl import threadpool_limits
    from khalasi_flow_sim import make_flow
    from khalasi_policy.train import env_config_from, load_config, sac_config_from

    sb3_parts()
    torch.set_num_threads(args.threads)
    cfg = load_config(CFG_DIR / f"{args.config}.yaml")
    cfg["flows"] = [args.flow]
    cfg["seed"] = args.seed
    cfg["train"]["warmup_steps"] = args.warmup
    cfg["sac"]["buffer_size"] = max(args.steps, 4 * int(cfg["sac"].get("batch_size", 256)))
    env_cfg = env_config_from(cfg)
    sac_cfg = sac_config_from(cfg, env_cfg)
    flow = make_flow(args.flow)
    n = int(cfg["train"]["num_envs"])
    k = int(cfg["train"]["updates_per_vector_step"])
    print(f"stable-baselines3 {stable_baselines3.__version__}, torch {torch.__version__}, threads {args.threads}; "
          f"config {args.config} ({n} envs, {k} updates per vector step, batch {sac_cfg.batch_size}), "
          f"flow {args.flow}", flush=True)

    lines = []
    with threadpool_limits(args.threads):
        if not args.skip_rates:
            env_one = sb3_vec_env(flow, env_cfg, 1)
            up, params = bench_updates(sac_cfg, env_one, args.seconds, args.chunk, args.seed)
            print(f"updates: {up}", flush=True)
            ev = bench_env(flow, env_cfg, n, args.seconds, max(1, args.chunk), args.seed)
            print(f"env: {ev}", flush=True)
            lines.append(f"1. SAC updates at batch {sac_cfg.batch_size} ({args.seconds:.0f} s wall each, "
                         f"alternating chunks of {args.chunk})")
            lines.append(f"   {'':30s} {'params':>9s} {'upd/s wall':>11s} {'upd/s CPU':>10s} {'SB3/ours (CPU)':>15s}")
            for name in ("ours", "sb3_separate", "sb3_shared"):
                w, c = up[name]
                lines.append(f"   {name:30s} {params[name]:9d} {w:11.1f} {c:10.1f} {c / up['ours'][1]:15.2f}")
            lines.append(f"2. env steps/s, {n} envs, random actions")
            lines.append(f"   {'':30s} {'wall':>11s} {'CPU':>10s} {'SB3/ours (CPU)':>15s}")
            for name in ("ours", "sb3_dummyvec"):
                w, c = ev[name]
                lines.append(f"   {name:30s} {w:11.0f} {c:10.0f} {c / ev['ours'][1]:15.2f}")
            lines.append(f"   training-loop rate at {k} updates per {n} env steps (CPU-time rates combined), "
                         f"and env steps in 120 min of one core:")
            e_o, e_s = ev["ours"][1], ev["sb3_dummyvec"][1]
            comb = {"ours": n / (n / e_o + k / up["ours"][1]),
                    "sb3_separate": n / (n / e_s + k / up["sb3_separate"][1]),
                    "sb3_shared": n / (n / e_s + k / up["sb3_shared"][1])}
            for name, r in comb.items():
                lines.append(f"   {name:30s} {r:11.1f} steps/s {r * 7200:12.0f} steps/120 min "
                             f"{r / comb['ours']:8.2f}x")
        if not args.skip_train:
            res = {}
            with tempfile.TemporaryDirectory() as tmp:
                pol, w, c = train_ours(cfg, args.steps, Path(tmp) / "ours")
                res["ours"] = (eval_summary(pol, flow, env_cfg, args.episodes, args.eval_seed), w, c)
            shares = {"shared": [True], "separate": [False], "both": [False, True]}[args.sb3_share]
            for shared in shares:
                ctl, w, c = train_sb3(cfg, env_cfg, sac_cfg, flow, args.steps, shared, args.seed)
                res[f"sb3_{'shared' if shared else 'separate'}"] = (
                    eval_summary(ctl, flow, env_cfg, args.episodes, args.eval_seed), w, c)
            lines.append(f"3. {args.steps} env steps ({args.warmup} shared warm-up), seed {args.seed}; deterministic "
                         f"evaluation on {args.episodes} episodes (seeds {args.eval_seed}+i), {args.flow}")
            lines.append(f"   {'':30s} {'train wall s':>12s} {'train CPU s':>12s} {'success':>8s} "
                         f"{'return':>9s} {'impulse (ok)':>13s} {'statuses'}")
            for name, (s, w, c) in res.items():
                lines.append(f"   {name:30s} {w:12.0f} {c:12.0f} {s['success']:8.2f} {s['return_mean']:9.1f} "
                             f"{s['thrust_impulse_mean']:13.0f} {s['statuses']}")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
