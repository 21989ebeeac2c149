"""scripts/coast_worlds.py: the stage screens' family worlds, by land or by drawn peak."""
import pytest
from khalasi_fixtures import load_script

from khalasi_flow_sim.family import draw_params


@pytest.fixture(scope="module")
def script():
    return load_script("coast_worlds")


def test_peak_worlds_are_the_first_whose_drawn_peak_is_in_range(script):
    worlds = script.peak_worlds(5, 2_960_000, 0.45, 0.80)
    seeds = [int(w.split(":")[1]) for w in worlds]
    assert len(seeds) == 5 and seeds == sorted(seeds) and seeds[0] >= 2_960_000
    assert all(0.45 <= draw_params(s).peak <= 0.80 for s in seeds)
    skipped = set(range(seeds[0], seeds[-1])) - set(seeds)
    assert all(not 0.45 <= draw_params(s).peak <= 0.80 for s in skipped)


def test_the_peak_range_is_checked_and_the_lists_print(script, capsys):
    with pytest.raises(SystemExit):
        script.main(["--peak", "0.8", "0.4"])
    assert "--peak needs 0 <= LO <= HI <= 0.95" in capsys.readouterr().err
    script.main(["--count", "3", "--first", "2960000", "--peak", "0.45", "0.80"])
    assert capsys.readouterr().out.split() == script.peak_worlds(3, 2_960_000, 0.45, 0.80)
