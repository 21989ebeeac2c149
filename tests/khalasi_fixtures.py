"""Helpers shared by the bringup / policy-node tests (not a test module)."""
from __future__ import annotations

from pathlib import Path


def untrained_policy_file(path: Path, seed: int = 0) -> Path:
    """A policy file (khalasi-policy-1) holding an untrained SAC actor: a real network, instantly made."""
    import torch

    from khalasi_policy.env import EnvConfig
    from khalasi_policy.policy import Policy, save_policy
    from khalasi_policy.sac import SAC, SACConfig

    torch.manual_seed(seed)
    cfg = EnvConfig()
    sac_cfg = SACConfig(grid_size=cfg.gpr.grid_size)
    save_policy(Policy(SAC(sac_cfg), sac_cfg, cfg, {"name": f"untrained-{seed}"}), path)
    return path
