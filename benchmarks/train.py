"""Training throughput: env steps/s and SAC updates/s for the shipped and paper configs.

    python benchmarks/train.py [--configs khalasi paper] [--seconds 20] [--threads 1]

For each config: the vectorised env (its num_envs, GPR grid, flows) stepped with
random actions, and SAC updates at its batch size on a filled buffer, each
timed separately; then the combined rate the training loop reaches with its
updates_per_vector_step.  torch and BLAS threads are pinned (--threads).
"""
import argparse
import os
import time
from pathlib import Path

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--configs", nargs="+", default=["khalasi", "paper"])
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    import torch
    from threadpoolctl import threadpool_limits

    from khalasi_flow_sim import make_flow
    from khalasi_policy.env import VectorNavigationEnv
    from khalasi_policy.sac import SAC, ReplayBuffer
    from khalasi_policy.train import env_config_from, load_config, sac_config_from

    torch.set_num_threads(args.threads)
    cfg_dir = Path(__file__).resolve().parents[1] / "src/khalasi_policy/khalasi_policy/configs"
    rows = []
    with threadpool_limits(args.threads):
        for name in args.configs:
            cfg = load_config(cfg_dir / f"{name}.yaml")
            env_cfg = env_config_from(cfg)
            sac_cfg = sac_config_from(cfg, env_cfg)
            flows = [make_flow(f) for f in cfg["flows"]]
            n = int(cfg["train"]["num_envs"])
            venv = VectorNavigationEnv(flows, n, env_cfg, seed=0)
            venv.reset()
            rng = np.random.default_rng(0)
            steps, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < args.seconds:
                venv.step(rng.uniform(-1, 1, (n, 2)))
                steps += n
            env_rate = steps / (time.perf_counter() - t0)
            agent = SAC(sac_cfg)
            small = type(sac_cfg)(**{**sac_cfg.__dict__, "buffer_size": 4 * sac_cfg.batch_size})
            buf = ReplayBuffer(small)
            N = sac_cfg.grid_size
            o = {"grid": rng.normal(size=(small.buffer_size, 4, N, N)).astype(np.float32),
                 "state": rng.normal(size=(small.buffer_size, 10)).astype(np.float32)}
            buf.add(o, rng.uniform(-1, 1, (small.buffer_size, 2)), rng.normal(size=small.buffer_size), o,
                    np.zeros(small.buffer_size))
            agent.update(buf.sample(sac_cfg.batch_size))
            ups, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < args.seconds:
                agent.update(buf.sample(sac_cfg.batch_size))
                ups += 1
            up_rate = ups / (time.perf_counter() - t0)
            k = int(cfg["train"]["updates_per_vector_step"])
            combined = n / (n / env_rate + k / up_rate)
            rows.append((name, n, N, env_rate, up_rate, k / n, combined))
    print(f"threads pinned to {args.threads} (torch + BLAS); {args.seconds:.0f} s per measurement")
    print(f"{'config':8s} {'envs':>4s} {'grid':>4s} {'env steps/s':>12s} {'updates/s':>10s} {'upd/step':>8s} "
          f"{'train env steps/s':>18s}")
    for name, n, N, e, u, r, c in rows:
        print(f"{name:8s} {n:4d} {N:4d} {e:12.0f} {u:10.1f} {r:8.3f} {c:18.0f}")


if __name__ == "__main__":
    main()
