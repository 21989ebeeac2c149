"""Helpers shared by the bringup / policy-node tests (not a test module)."""
from __future__ import annotations

import sys
from pathlib import Path


def untrained_policy_file(path: Path, seed: int = 0, observation=None, max_steps: int | None = None) -> Path:
    """A policy file (khalasi-policy-1) holding an untrained SAC actor: a real network, instantly made.

    ``observation`` (an ObservationConfig) widens its inputs (chart, time left); ``max_steps`` its step budget.
    """
    import torch

    from khalasi_policy.env import EnvConfig
    from khalasi_policy.policy import Policy, save_policy
    from khalasi_policy.sac import SAC, SACConfig

    from dataclasses import replace

    torch.manual_seed(seed)
    cfg = EnvConfig()
    if observation is not None:
        cfg = replace(cfg, observation=observation)
    if max_steps is not None:
        cfg = replace(cfg, max_steps=int(max_steps))
    sac_cfg = SACConfig(grid_size=cfg.gpr.grid_size, grid_channels=cfg.observation.grid_channels,
                        state_dim=cfg.observation.state_dim)
    save_policy(Policy(SAC(sac_cfg), sac_cfg, cfg, {"name": f"untrained-{seed}"}), path)
    return path


def load_script(name: str):
    """A ``scripts/NAME.py`` as a module (scripts are not a package), to test its functions and main()."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    # registered before it runs, as importlib's recipe does: a dataclass under postponed annotations looks
    # its module up in sys.modules
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
