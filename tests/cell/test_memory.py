"""The planner's memory of failed grasps decides from the depth image alone."""

from types import SimpleNamespace

import numpy as np
from _scenes import tote_view

from binpick.cell.planner import Planner
from binpick.config import load_config
from binpick.perception import pile

BOX = [0.02, 0.02, 0.025]


def _planner():
    return Planner(SimpleNamespace(cfg=load_config()))


def test_a_failed_spot_is_skipped_until_the_image_there_changes():
    planner = _planner()
    here, moved = tote_view([(0.5, 0.0, BOX, 0.0)]), tote_view([(0.6, 0.1, BOX, 0.0)])
    point = np.array([0.5, 0.0, 0.03])
    planner.remember_failure(point)
    planner.look(*pile.heights(here))
    assert planner.near_failure(point + [0.01, 0.0, 0.0])
    assert not planner.near_failure(point + [0.1, 0.0, 0.0])
    planner.look(*pile.heights(here))
    assert planner.near_failure(point)
    planner.look(*pile.heights(moved))
    assert not planner.near_failure(point)


def test_a_spot_out_of_attempts_is_left_alone():
    planner = _planner()
    moved = [tote_view([(0.5 + 0.05 * (k % 2), 0.0, BOX, 0.0)]) for k in range(4)]
    point = np.array([0.5, 0.0, 0.03])
    for k in range(3):  # each failure nudged the part: the image changed every time
        planner.remember_failure(point)
        planner.look(*pile.heights(moved[k]))
        planner.look(*pile.heights(moved[k + 1]))
        assert not planner.failed[-1].live
    assert planner.near_failure(point)  # three failures there: left alone
    assert not planner.near_failure(point + [0.05, 0.0, 0.0])
