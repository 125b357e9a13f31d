"""30 objects start in the default cell for every seed: the pile is dumped clear of the arm."""

import pytest

from binpick.cell.referee import Referee
from binpick.cell.workcell import Workcell
from binpick.config import load_config


def _fits(seed: int) -> None:
    wc = Workcell(load_config(overrides=[f"seed={seed}"]))
    try:
        assert len(Referee(wc).in_source()) == 30
        # Once built, the pile collides with the arm again: nothing rests inside the hand.
        assert not any(wc.robot.touching(o.body) for o in wc.objects)
    finally:
        wc.close()


@pytest.mark.parametrize("seed", [103, 209, 400])
def test_thirty_objects_start_for_seeds_that_once_did_not_fit(seed):
    _fits(seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [208, 210, 211, 212, 213, 214])
def test_thirty_objects_start_for_more_seeds(seed):
    _fits(seed)


@pytest.mark.slow
def test_thirty_objects_start_for_a_hundred_seeds():
    for seed in range(100):
        _fits(seed)
