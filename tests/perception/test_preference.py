"""The cell's grasp preferences: grasps across the middle of the object as seen, and narrow holds, rank
above off-centre and wide ones."""

import numpy as np
import pytest
from _scenes import tote_view

from binpick.perception.grasp import Grasp, top_down_rotation
from binpick.perception.preference import levers, preferred


def _grasp(x, y, score=0.5):
    return Grasp(np.array([x, y, 0.02]), top_down_rotation((0.0, 1.0)), 0.04, score)


def test_the_lever_is_the_distance_from_the_objects_middle_to_the_closing_line():
    # A 14 x 3 cm bar along x, and a cube beside it: grasps close across the bar (along y).
    req = tote_view([(0.45, 0.0, [0.07, 0.015, 0.02], 0.0), (0.6, 0.1, [0.02, 0.02, 0.02], 0.0)])
    mid, end, cube = _grasp(0.45, 0.0), _grasp(0.50, 0.0), _grasp(0.6, 0.1)
    lever = levers(req, [mid, end, cube])
    assert lever[0] == pytest.approx(0.0, abs=0.005)
    assert lever[1] == pytest.approx(0.05, abs=0.008)
    assert lever[2] == pytest.approx(0.0, abs=0.005)  # its own region, not the bar's


def test_centring_reorders_by_score_and_zero_weight_leaves_grasps_alone():
    req = tote_view([(0.45, 0.0, [0.07, 0.015, 0.02], 0.0)])
    end, mid = _grasp(0.51, 0.0, score=0.6), _grasp(0.45, 0.0, score=0.5)
    assert preferred(req, [end, mid], 0.0, 0.0) == [end, mid]
    scored = preferred(req, [end, mid], 0.3, 0.0)
    assert scored[0].score == pytest.approx(0.3, abs=0.01)  # a 6 cm lever takes the full 0.3
    assert scored[1].score == pytest.approx(0.5, abs=0.01)


def test_wide_openings_lose_score_in_proportion():
    req = tote_view([(0.45, 0.0, [0.07, 0.015, 0.02], 0.0)])
    narrow, wide, wider = (
        Grasp(np.array([0.45, 0.0, 0.02]), top_down_rotation((0.0, 1.0)), w, 0.5) for w in (0.04, 0.055, 0.07)
    )
    scores = [g.score for g in preferred(req, [narrow, wide, wider], 0.0, 0.2)]
    assert scores == pytest.approx([0.5, 0.4, 0.3], abs=1e-6)
