"""benchmarks/sac_vs_sb3.py: SB3's side is the same network as ours, and its wrapper evaluates.

Skipped unless the optional extra is installed (pip install -e '.[bench]').
"""
import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from flows_for_tests import VortexStreet
from khalasi_policy.env import EnvConfig, NavigationEnv
from khalasi_policy.evaluation import evaluate_controller
from khalasi_policy.sac import SAC, GridEncoder, SACConfig

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "sac_vs_sb3.py"


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread, as the benchmark runs (multi-threaded tiny convolutions crawl on a busy machine)."""
    import torch
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("sac_vs_sb3", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _one_env(cfg=EnvConfig()):
    from stable_baselines3.common.vec_env import DummyVecEnv
    return DummyVecEnv([lambda: NavigationEnv(VortexStreet(), cfg)])


def _count(module):
    return sum(p.numel() for p in module.parameters())


def test_sb3_policy_has_our_architecture(bench):
    cfg = SACConfig()
    env = _one_env()
    shared = bench.make_sb3(env, cfg, shared=True, buffer_size=64, seed=0)
    separate = bench.make_sb3(env, cfg, shared=False, buffer_size=64, seed=0)
    ours = SAC(cfg)
    # shared: one CNN + its target copy, actor, twin critics + targets: exactly our parameter count
    # (our log_alpha is a module parameter, SB3's log_ent_coef is not)
    assert _count(shared.policy) == _count(ours) - 1
    # SB3's default gives the critic a CNN of its own: one GridEncoder more
    assert _count(separate.policy) == _count(ours) - 1 + _count(GridEncoder(cfg))
    assert shared.policy.actor.features_extractor is shared.policy.critic.features_extractor
    assert separate.policy.actor.features_extractor is not separate.policy.critic.features_extractor
    assert shared.policy.actor.features_dim == cfg.feature_dim + cfg.state_dim


def test_sb3_controller_runs_through_evaluate(bench):
    env_cfg = replace(EnvConfig(), max_steps=15)
    model = bench.make_sb3(_one_env(env_cfg), SACConfig(), shared=True, buffer_size=64, seed=0)
    ctl = bench.SB3Controller(model)
    recs = evaluate_controller(ctl, VortexStreet(), "vertical", 3, seed=5, config=env_cfg)
    assert len(recs) == 3 and all(r is not None for r in recs)
    assert all(1 <= r["steps"] <= 15 for r in recs)
    env = NavigationEnv(VortexStreet(), env_cfg)
    obs, _ = env.reset(seed=1)
    batch = {k: np.stack([v, v]) for k, v in obs.items()}
    a = ctl.act(batch, deterministic=True)
    assert a.shape == (2, 2) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_allclose(a[0], a[1])   # deterministic: same obs, same action


def test_warmup_transitions_are_reproducible_and_keep_final_obs(bench):
    env_cfg = replace(EnvConfig(), max_steps=6)   # short episodes: auto-resets happen within the warm-up
    n, warmup = 3, 30
    trans = list(bench.warmup_transitions(VortexStreet(), env_cfg, n, warmup, seed=0))
    again = list(bench.warmup_transitions(VortexStreet(), env_cfg, n, warmup, seed=0))
    assert len(trans) == warmup // n
    for (o, _nx, a, r, _d), (o2, _nx2, a2, r2, _d2) in zip(trans, again):   # reproducible from the seed
        np.testing.assert_array_equal(a, a2)
        np.testing.assert_array_equal(o["grid"], o2["grid"])
        np.testing.assert_array_equal(r, r2)
    # an episode that ends (timeout at 6 steps) stores its final obs as next obs, not the reset obs
    ended = [(i, t) for t, (o, nx, a, r, d) in enumerate(trans[:-1]) for i in range(n)
             if not np.allclose(trans[t + 1][0]["state"][i], nx["state"][i])]
    assert ended, "expected auto-resets within the warm-up"
    assert all(np.all(np.abs(a) <= 1) for _, _, a, _, _ in trans)


def test_train_sb3_learns_through_episode_ends(bench):
    """Prefill + learn over several auto-resets (SB3's episode logging reads the Monitor's info)."""
    env_cfg = replace(EnvConfig(), max_steps=6)
    sac_cfg = SACConfig(batch_size=8, hidden=16, channels=(4, 4), feature_dim=8)
    cfg = {"train": {"num_envs": 2, "warmup_steps": 8, "updates_per_vector_step": 2}}
    ctl, wall, cpu = bench.train_sb3(cfg, env_cfg, sac_cfg, VortexStreet(), 60, shared=True, seed=0)
    model = ctl.model
    assert model.num_timesteps == 60 - 8
    assert model._n_updates == 2 * (60 - 8) // 2
    assert model._episode_num >= 4          # episodes ended during learn (6-step timeouts)
    assert model.replay_buffer.pos == 60 // 2
    assert wall > 0 and cpu > 0
