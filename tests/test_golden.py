"""Golden records: the shipped policies still fly what the committed results/ say they flew.

* A fixed batch of observations gives the committed actions of each shipped policy (to 1e-5).
* Replaying the first oscillating-cylinder vertical episodes of the paper's evaluation
  (seed 0, the same episode seeds and indices as ``results/paper_records.json``) gives the same
  status and step count, and the thrust impulse and electrical energy within 0.1 %.  Not bit for
  bit: float rounding differs across platforms (another machine replayed these episodes within
  4e-3 N s).

``python tests/test_golden.py --write`` rewrites ``tests/data/golden_actions.json`` from the current
shipped policies: do that only when a policy is deliberately replaced.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from khalasi_policy import load_policy

REPO = Path(__file__).resolve().parents[1]
GOLDEN_ACTIONS = Path(__file__).with_name("data") / "golden_actions.json"
PAPER_RECORDS = REPO / "results" / "paper_records.json"
POLICIES = ("khalasi", "khalasi_wakes", "naive")
EPISODES = 6          # oscillating-cylinder vertical episodes 0 .. EPISODES - 1


def golden_observations(grid: int, n: int = 8, seed: int = 20261217) -> dict:
    """Observations in the ranges the policies meet (see ``observation.build_observation``): GPR mean
    channels ~ +-0.5, std channels in [0, 1]; the goal mostly ahead (offset / 100 m), surge below
    cruise, modest flow, vorticity and divergence, a consistent (cos, sin) heading."""
    rng = np.random.default_rng(seed)
    g = np.empty((n, 4, grid, grid), dtype=np.float32)
    g[:, :2] = rng.normal(scale=0.4, size=(n, 2, grid, grid))
    g[:, 2:] = rng.uniform(0.05, 0.6, size=(n, 2, grid, grid))
    yaw = rng.uniform(-np.pi, np.pi, n)
    state = np.column_stack([rng.uniform(0.2, 2.7, n), rng.uniform(-0.4, 0.4, n), rng.uniform(0.0, 1.2, n),
                             rng.normal(scale=0.2, size=n), rng.normal(scale=0.4, size=(n, 2)),
                             rng.normal(scale=0.1, size=(n, 2)), np.cos(yaw), np.sin(yaw)])
    return {"grid": g, "state": state.astype(np.float32)}


def widened(obs: dict, channels: int, state_dim: int, seed: int = 20261218, route_remaining: bool = False) -> dict:
    """``obs`` with what a chart-aware policy also reads: grid channel 4 the chart (water, with a dry
    patch in some rows), state entry 10 the time left, and with ``route_remaining`` the chart route's remaining
    length (m, 20-300: shorter than the steer point's distance in some rows, longer in others); the base
    observation is left as it was."""
    rng = np.random.default_rng(seed)
    n, _, grid, _ = obs["grid"].shape
    g, st = obs["grid"], obs["state"]
    if channels > g.shape[1]:
        chart = np.ones((n, 1, grid, grid), dtype=np.float32)
        for i in range(0, n, 2):
            r, c = rng.integers(0, grid - 3, 2)
            chart[i, 0, r:r + 3, c:c + 3] = 0.0
        g = np.concatenate([g, chart], axis=1)
    if state_dim > st.shape[1]:
        st = np.concatenate([st, rng.uniform(0.1, 1.0, (n, 1)).astype(np.float32)], axis=1)
    out = {"grid": g, "state": st}
    if route_remaining:                   # drawn last, so the keys above are those of files written before it
        out["route_remaining"] = rng.uniform(20.0, 300.0, n).astype(np.float32)
    return out


def _actions(name: str) -> np.ndarray:
    pol = load_policy(name)
    cfg = pol.sac_config
    obs = widened(golden_observations(cfg.grid_size), cfg.grid_channels, cfg.state_dim,
                  route_remaining=pol.env_config.observation.route_remaining)
    return pol.act(obs, deterministic=True)


def test_shipped_policies_give_the_committed_actions():
    golden = json.loads(GOLDEN_ACTIONS.read_text())
    assert sorted(golden) == sorted(POLICIES)
    for name in POLICIES:
        want = np.array(golden[name])
        got = _actions(name)
        assert got.shape == want.shape == (8, 2)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-5, err_msg=f"shipped policy {name!r} changed")
    for a, b in (("khalasi", "naive"), ("khalasi", "khalasi_wakes")):                # the check tells them apart
        assert not np.allclose(golden[a], golden[b], atol=1e-2)


@pytest.fixture(scope="module")
def committed_episodes():
    blob = json.loads(PAPER_RECORDS.read_text())
    rs = [r for r in blob["records"] if r["controller"] == "khalasi" and r["flow"] == "oscillating_cylinder"
          and r["layout"] == "vertical" and r["episode_index"] < EPISODES]
    assert blob["seed"] == 0 and sorted(r["episode_index"] for r in rs) == list(range(EPISODES))
    return sorted(rs, key=lambda r: r["episode_index"])


@pytest.mark.slow
def test_shipped_policy_replays_the_committed_episodes(committed_episodes):
    from khalasi_flow_sim import make_flow
    from khalasi_policy.evaluation import evaluate_controller

    pol = load_policy("khalasi")
    got = evaluate_controller(pol, make_flow("oscillating_cylinder", progress=False), "vertical", EPISODES, seed=0,
                   config=pol.env_config)
    assert any(r["success"] for r in got) and sum(r["steps"] for r in got) > 1000   # real episodes replayed
    for want, rec in zip(committed_episodes, got, strict=True):
        ep = want["episode_index"]
        assert (rec["episode_index"], rec["seed"]) == (ep, want["seed"])
        np.testing.assert_allclose(rec["start"], want["start"], atol=1e-9, err_msg=f"episode {ep}: start")
        assert (rec["status"], rec["steps"]) == (want["status"], want["steps"]), f"episode {ep}"
        for key in ("thrust_impulse", "electrical"):
            assert rec[key] == pytest.approx(want[key], rel=1e-3), f"episode {ep}: {key}"


def _write() -> None:
    GOLDEN_ACTIONS.parent.mkdir(exist_ok=True)
    GOLDEN_ACTIONS.write_text(json.dumps({n: _actions(n).tolist() for n in POLICIES}, indent=1) + "\n")
    print(f"wrote {GOLDEN_ACTIONS}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python tests/test_golden.py --write")
    _write()
