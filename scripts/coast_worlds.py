"""Print stage 6's coastal tuning worlds: the first 20 family worlds from family:2000000 on whose chart has land.

    python scripts/coast_worlds.py [--count 20] [--first 2000000] [--peak LO HI]

With ``--peak`` the selection is instead by the world's drawn peak speed (m/s, ``family.draw_params``, no flow
built): the first COUNT worlds from FIRST on whose peak lies in [LO, HI] (stages 22-23's moderate worlds).

Past the training seeds (0-4999) and the snapshot selection's (from 1,000,000); docs/generalisation.md, stage 6.
"""
from __future__ import annotations

import argparse

from khalasi_flow_sim import Chart, make_flow


def coast_worlds(count: int = 20, first: int = 2_000_000) -> list[str]:
    seeds, s = [], first
    while len(seeds) < count:
        if (~Chart.of_flow(make_flow(f"family:{s}"), 1.0).water).any():
            seeds.append(f"family:{s}")
        s += 1
    return seeds


def peak_worlds(count: int, first: int, lo: float, hi: float) -> list[str]:
    from khalasi_flow_sim.family import draw_params

    seeds, s = [], first
    while len(seeds) < count:
        if lo <= draw_params(s).peak <= hi:
            seeds.append(f"family:{s}")
        s += 1
    return seeds


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--first", type=int, default=2_000_000)
    ap.add_argument("--peak", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                    help="select by the drawn peak speed (m/s) instead of by land")
    args = ap.parse_args(argv)
    if args.peak is not None and not (0.0 <= args.peak[0] <= args.peak[1] <= 0.95):
        ap.error("--peak needs 0 <= LO <= HI <= 0.95 m/s (the family's peaks are drawn in 0.05-0.95)")
    worlds = (peak_worlds(args.count, args.first, *args.peak) if args.peak is not None
              else coast_worlds(args.count, args.first))
    print(" ".join(worlds))


if __name__ == "__main__":
    main()
