"""The impulse breakdown (scripts/impulse_breakdown.py): per-step impulse adds up to the env's, bound steps are the
action map's, and a user mistake is a one-line error."""
from dataclasses import replace

import numpy as np
import pytest
from flows_for_tests import UniformFlow
from khalasi_fixtures import load_script

from khalasi_policy.policy import Policy, load_policy, with_shield


@pytest.fixture(scope="module")
def script():
    return load_script("impulse_breakdown")


def _short(policy: Policy, steps: int = 150) -> Policy:
    return Policy(policy.agent, policy.sac_config, replace(policy.env_config, max_steps=steps), policy.meta)


def test_per_step_impulse_adds_up_to_the_envs_and_an_unshielded_policy_is_never_bound(script):
    traces = script.trace_episodes(_short(load_policy("khalasi_wakes")), UniformFlow(-0.3, 0.0), "vertical", 2,
                                   seed=3)
    assert len(traces) == 2
    for t in traces:
        assert len(t.impulse) == len(t.bound) == len(t.distance) > 0
        assert t.impulse.sum() == pytest.approx(t.thrust_impulse, rel=1e-9)
        assert not t.bound.any()          # khalasi_wakes has no shield, onshore floor or governor


def test_a_shield_against_a_head_current_binds_and_the_bins_partition_the_impulse(script):
    pol = _short(with_shield(load_policy("khalasi_wakes"), speed=0.6, floor=0.0))
    traces = script.trace_episodes(pol, UniformFlow(-0.3, 0.0), "vertical", 2, seed=3)
    assert any(t.bound.any() for t in traces)
    s = script.summarise(traces, [0, 1])
    assert s["episodes"] == 2
    assert 0.0 < s["bound_step_share"] <= 1.0 and 0.0 < s["bound_impulse_share"] <= 1.0
    assert sum(imp for imp, _ in s["bins"]) == pytest.approx(s["impulse"])
    assert sum(st for _, st in s["bins"]) == pytest.approx(s["steps"])
    assert s["steps"] == pytest.approx(np.mean([len(t.impulse) for t in traces]))
    assert 0.0 <= s["astern_share"] <= 1.0 and 0.0 <= s["opposed_share"] <= 1.0 and s["ground_path"] > 0
    for t in traces:                  # astern and opposed are parts of the step's impulse, never more
        assert np.all(t.astern <= t.impulse + 1e-12) and np.all(t.opposed <= t.impulse + 1e-12)
        assert np.all(t.astern >= 0) and np.all(t.opposed >= -1e-12)
    table = script.markdown({"shielded": s})
    assert table.count("\n") == 2 and "| shielded | 2 |" in table


def test_a_baseline_is_traced_under_the_config_it_is_flown_with_and_never_bound(script):
    from khalasi_policy.controllers import GoToGoalController
    from khalasi_policy.env import EnvConfig

    cfg = replace(EnvConfig(), max_steps=120)
    traces = script.trace_episodes(GoToGoalController(cruise=0.35), UniformFlow(0.2, 0.0), "vertical", 2, seed=1,
                                   config=cfg)
    for t in traces:
        assert 0 < len(t.impulse) <= 120 and not t.bound.any()
        assert t.impulse.sum() == pytest.approx(t.thrust_impulse, rel=1e-9)
    with pytest.raises(ValueError, match="needs the env config"):
        script.trace_episodes(GoToGoalController(), UniformFlow(), "vertical", 1, seed=1)


def test_an_unknown_case_or_policy_is_a_one_line_error(script, capsys):
    with pytest.raises(SystemExit) as exc:
        script.main(["--policy", "khalasi", "--case", "no_such/case"])
    assert exc.value.code == 2
    assert "unknown case 'no_such/case'" in capsys.readouterr().err
    assert script.main(["--policy", "/nonexistent.pt", "--flow", "double_gyre", "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("impulse_breakdown:") and "\n" not in err
