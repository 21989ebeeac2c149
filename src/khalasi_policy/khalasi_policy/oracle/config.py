"""The oracle's discretisation (:class:`OracleConfig`) and its action set (:func:`actions`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from khalasi_thrusters import VesselParams


@dataclass(frozen=True)
class OracleConfig:
    """Discretisation of the oracle's dynamic programme (see :func:`solve_oracle`)."""

    cell: float = 2.5                    # m, value-grid spacing (converge_oracle refines it)
    time_step: float = 0.5               # s, DP time step (a multiple of the env's dt; 0.5 s = the env's own)
    headings: int = 16                   # water-velocity directions
    speeds: tuple = (0.4, 0.8, 1.2)      # m/s water speed levels (drift, 0, is always included)
    rollout_margin: float = 0.1          # fraction of the step limit kept in reserve by the rollout policy
    rollout_headings: int = 64           # finer heading set for the rollout's greedy choice
    shortfall_penalty: float = 5.0       # stopping cost per metre short of the goal, in units of c_s
    # How V is read between nodes.  "bicubic" (Catmull-Rom) is the default: bilinear
    # interpolation overestimates a convex value and the error piles up over every DP step, so a
    # finer time step can *raise* the bilinear value, while the Catmull-Rom one falls, as more
    # control freedom must (docs/oracle.md has the measured tables).
    # "monotone" is Catmull-Rom clipped to the range of the four nodes of its cell (quasi-monotone,
    # Bermejo & Staniforth 1992): no new minima for the DP's min over actions to pick.
    interpolation: str = "bicubic"       # "bicubic" | "monotone" | "bilinear"
    # "direct" interpolates V at every node's every arrival point; "split" takes the min over
    # actions on the nodes first (fixed stencils) and interpolates once per node, about an order
    # of magnitude faster, so finer cells are in reach (see split.SplitSweep and docs/oracle.md).
    scheme: str = "direct"               # "direct" | "split"

    def __post_init__(self):
        if self.interpolation not in ("bicubic", "monotone", "bilinear"):
            raise ValueError("OracleConfig.interpolation must be 'bicubic', 'monotone' or 'bilinear', got "
                             f"{self.interpolation!r}")
        if self.scheme not in ("direct", "split"):
            raise ValueError(f"OracleConfig.scheme must be 'direct' or 'split', got {self.scheme!r}")
        if self.scheme == "split" and self.interpolation == "bicubic":
            # Unclipped Catmull-Rom undershoots at the kinks of the min it reads, the clamp at 0
            # keeps the undershoot, and the goal's zero spreads until V is 0 everywhere.
            raise ValueError("OracleConfig.scheme='split' needs interpolation 'monotone' or 'bilinear' (the "
                             "split scheme interpolates a min over actions, and bicubic's undershoot there grows)")


def actions(headings: int, speeds, params: VesselParams):
    """Drift plus ``headings x speeds`` water velocities (ux, uy)."""
    sp = np.asarray([s for s in speeds if s > 0], dtype=np.float64)
    if np.any(sp > params.max_speed + 1e-9):
        raise ValueError(f"oracle speed levels {tuple(speeds)} exceed the vessel's max speed {params.max_speed:.2f}")
    th = 2 * np.pi * np.arange(int(headings)) / int(headings)
    ux = np.concatenate([[0.0], (sp[:, None] * np.cos(th)[None]).ravel()])
    uy = np.concatenate([[0.0], (sp[:, None] * np.sin(th)[None]).ravel()])
    return ux, uy
