"""Where the shared ocean-current samples are (``../shared/data/ocean`` or ``$KHALASI_OCEAN_DATA``).

Tests that need them are marked ``@needs_ocean`` and skip cleanly when they are absent.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLES = ("met_arctic20km_2017-02.nc", "noaa_rtofs_washington_2024-10.nc")


def ocean_dir() -> Path | None:
    for d in (os.environ.get("KHALASI_OCEAN_DATA"), REPO.parent / "shared" / "data" / "ocean"):
        if d and all(Path(d, name).exists() for name in SAMPLES):
            return Path(d)
    return None


OCEAN = ocean_dir()
needs_ocean = pytest.mark.skipif(OCEAN is None, reason="ocean samples not found in ../shared/data/ocean "
                                                      "or $KHALASI_OCEAN_DATA")
