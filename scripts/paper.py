"""Reproduce the paper's tables and figures on our code: ``make paper`` (or ``make paper-quick``).

    .venv/bin/python scripts/paper.py [--quick] [--out results] [--workers 2] [--no-oracle]
                                      [--khalasi khalasi] [--naive naive] [--allow-standin]

The command line of :mod:`khalasi_policy.report` (what each table and figure
is, and every option: ``--help``); results go to ``results/`` of this checkout.
"""
from __future__ import annotations

from pathlib import Path

from khalasi_policy.report.run import main

REPO = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    raise SystemExit(main(repo=REPO))
