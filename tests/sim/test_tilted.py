import numpy as np
from _scenes import tote_view

from binpick.perception.analytic import propose_analytic
from binpick.perception.tilted import propose_tilted

# A tall box standing 2 mm from the tote's +y wall (the tote's interior spans y = +-0.17).
AGAINST_WALL = [(0.5, 0.148, [0.02, 0.02, 0.04], 0.0)]


def test_a_level_hand_has_no_grasp_on_a_box_against_the_wall():
    req = tote_view(AGAINST_WALL)
    assert not [g for g in propose_analytic(req) if np.linalg.norm(g.position[:2] - [0.5, 0.148]) < 0.04]


def test_a_tilted_hand_reaches_it_leaning_toward_the_wall():
    req = tote_view(AGAINST_WALL)
    grasps = propose_tilted(req)
    assert grasps
    best = grasps[0]
    assert np.linalg.norm(best.position[:2] - [0.5, 0.148]) < 0.015
    approach, opening = best.rotation[:, 2], best.rotation[:, 1]
    assert approach[2] < -0.5 and approach[1] > np.sin(np.radians(25))  # down, and toward the wall
    assert abs(opening[2]) < 1e-6 and abs(opening[0]) > np.cos(np.radians(15))  # level, along the wall
    assert 0.04 < best.width_m <= 0.08
    assert np.allclose(best.rotation.T @ best.rotation, np.eye(3), atol=1e-6)


def test_nothing_tilted_in_an_empty_tote():
    assert propose_tilted(tote_view([(0.5, 0.0, [0.0005, 0.0005, 0.0005], 0.0)])) == []
