"""Seeded lattice-Boltzmann training wakes: ``make_flow("wake:SEED")``.

The analytic family (:mod:`.family`) has vortices and currents but no wake: no
world where a current sheds eddies behind an obstacle and runs slower or faster
than the boat expects.  A policy trained on it and the three named wakes at
their full 0.5 m/s inflow learned that a wake is a helping current (it times out
in every named wake at a quarter inflow).  These worlds are wakes of the same
solver (:mod:`.lbm`, the paper's 300 m x 100 m channel, inflow from the west)
behind **random islands** at **random inflow speeds**, drawn from the seed:

* 1-3 circular islands, diameters 6-16 m, centres at x in [0.08, 0.5] W, y in
  [0.15, 0.85] H, at least 6 m of water between two islands;
* an inflow speed log-uniform in [0.08, 0.6] m/s (a wake's peak is about 1.4-1.9x
  its inflow, so from near-still water to the vessel's limit);
* a Reynolds number (on the largest island's diameter) uniform in [20, 150],
  capped at what the lattice holds at that inflow (``max_stable_reynolds``):
  steady wakes below ~47, shedding above.

None of them is an evaluation flow: the named wakes (and their half- and
quarter-inflow test cases) have one cylinder of 10 m at x = W / 5 on the axis or
two at H / 3 and 2 H / 3, which a continuous draw does not produce (and
:func:`draw_config` refuses, should one come close).  Seeds from
:data:`~.family.VALIDATION_SEED0` on are held out for snapshot selection.

A wake costs 20-70 s of one core to compute (slower inflows spin up for more
lattice steps, as spin-up is counted in flow-throughs) and is cached like the
named wakes (``KHALASI_CACHE``); ``python -m khalasi_flow_sim.wake_family FIRST END
--workers N`` builds a range of seeds ahead of a training run.
"""
from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from .family import VALIDATION_SEED0
from .field import FlowError, parse_seed
from .lbm import CylinderFlow, CylinderFlowConfig, LAYOUTS

INFLOW = (0.08, 0.6)        # m/s, log-uniform
DIAMETER = (6.0, 16.0)      # m
REYNOLDS = (20.0, 150.0)
GAP = 6.0                   # m of water at least between two islands
_STREAM = 0x77616B65        # "wake": this module's random stream, apart from the analytic family's

__all__ = ["VALIDATION_SEED0", "draw_config", "make_wake_flow"]


# The named wakes' cylinders (centre at t = 0, diameter), from their own configs.
_NAMED = [(centre, named.diameter) for named in (CylinderFlowConfig(layout=lay) for lay in LAYOUTS if lay != "islands")
          for centre in named.cylinder_centres(0.0)]


def _near_named(cfg: CylinderFlowConfig) -> bool:
    """True when an island sits within 3 m of a named wake's cylinder with a diameter within 1 m of its."""
    return any(abs(d - nd) < 1.0 and np.hypot(x - nx, y - ny) < 3.0
               for x, y, d in cfg.islands for (nx, ny), nd in _NAMED)


def draw_config(seed: int) -> CylinderFlowConfig:
    """The wake of ``seed`` (module docstring); the same seed gives the same config on every machine."""
    rng = np.random.default_rng([_STREAM, int(seed)])
    base = CylinderFlowConfig()
    W, H = base.width, base.height
    for _ in range(1000):
        n = int(rng.choice([1, 2, 3], p=[0.5, 0.3, 0.2]))
        islands = []
        for _ in range(n):
            for _ in range(100):
                d = float(rng.uniform(*DIAMETER))
                x = float(rng.uniform(0.08, 0.5) * W)
                y = float(rng.uniform(0.15, 0.85) * H)
                if all(np.hypot(x - x2, y - y2) >= 0.5 * (d + d2) + GAP for x2, y2, d2 in islands):
                    islands.append((round(x, 2), round(y, 2), round(d, 2)))
                    break
        speed = float(np.exp(rng.uniform(np.log(INFLOW[0]), np.log(INFLOW[1]))))
        ref = max(d for _, _, d in islands)
        re = float(rng.uniform(*REYNOLDS))
        # Re 1 always passes the stability check; the drawn Re is then capped where this lattice holds
        cfg = CylinderFlowConfig(layout="islands", islands=tuple(islands), diameter=ref,
                                 inflow_speed=round(speed, 4), reynolds=1.0)
        cfg = replace(cfg, reynolds=round(max(min(re, 0.98 * cfg.max_stable_reynolds), 1.0), 2))
        if not _near_named(cfg):
            return cfg
    raise FlowError(f"wake:{seed}: no draw away from the named wakes in 1000 tries")  # pragma: no cover


def make_wake_flow(spec: str, progress: bool = True) -> CylinderFlow:
    """``"wake:SEED"`` -> that wake (computed once, then read from the cache)."""
    parts = str(spec).split(":")
    bad = f"wake flow must be 'wake:SEED' with an integer SEED >= 0, got {spec!r}"
    if len(parts) != 2:
        raise FlowError(bad)
    seed = parse_seed(parts[1], bad)
    flow = CylinderFlow(draw_config(seed), progress=progress)
    flow.params = {**flow.params, "wake_seed": seed}
    flow.wake_seed = seed
    return flow


def _build(seed: int) -> str:
    flow = make_wake_flow(f"wake:{seed}", progress=False)
    c = flow.cfg
    return (f"wake:{seed}: {len(c.islands)} island(s), inflow {c.inflow_speed:.3f} m/s, Re {c.reynolds:.0f}, "
            f"peak {flow.peak_speed:.2f} m/s{' (cached)' if flow.from_cache else ''}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m khalasi_flow_sim.wake_family",
                                 description="compute and cache the training wakes wake:FIRST .. wake:END-1")
    ap.add_argument("first", type=int)
    ap.add_argument("end", type=int)
    ap.add_argument("--workers", type=int, default=1)
    a = ap.parse_args(argv)
    if not 0 <= a.first < a.end:
        ap.error(f"need 0 <= FIRST < END, got {a.first} {a.end}")
    seeds = range(a.first, a.end)
    with ProcessPoolExecutor(max_workers=max(1, a.workers)) as pool:
        for line in pool.map(_build, seeds):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
