"""Print stage 6's coastal tuning worlds: the first 20 family worlds from family:2000000 on whose chart has land.

    python scripts/coast_worlds.py [--count 20] [--first 2000000]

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


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--first", type=int, default=2_000_000)
    args = ap.parse_args(argv)
    print(" ".join(coast_worlds(args.count, args.first)))


if __name__ == "__main__":
    main()
