import numpy as np
from _scenes import tote_view

from binpick.perception.analytic import propose_analytic


def _scene_with_a_box(half_extents, yaw):
    return tote_view([(0.52, 0.03, half_extents, yaw)])


def test_grasps_a_lone_box_across_its_short_side():
    yaw = 0.4
    req = _scene_with_a_box([0.06, 0.02, 0.025], yaw)
    grasps = propose_analytic(req)
    assert grasps, "a lone 4 cm wide box must be graspable"
    best = grasps[0]
    assert np.linalg.norm(best.position[:2] - [0.52, 0.03]) < 0.05
    short_axis = np.array([-np.sin(yaw), np.cos(yaw)])
    assert abs(best.rotation[:2, 1] @ short_axis) > np.cos(np.radians(15))
    assert 0.04 < best.width_m <= 0.08
    assert 0.0 < best.position[2] < 0.05
    assert np.allclose(best.rotation[:, 2], [0, 0, -1])
    assert [g.score for g in grasps] == sorted((g.score for g in grasps), reverse=True)


def test_nothing_to_grasp_in_an_empty_tote():
    req = _scene_with_a_box([0.0005, 0.0005, 0.0005], 0.0)
    assert propose_analytic(req) == []


def test_too_wide_for_the_stroke_is_refused():
    req = _scene_with_a_box([0.07, 0.07, 0.03], 0.0)
    assert propose_analytic(req) == []


def test_a_flat_part_is_held_by_the_pads_lower_band_with_the_fingertips_just_above_the_floor():
    # A 1.1 cm tall bar: the TCP cannot go 6 mm below its top without the fingertips in the floor, but the pads'
    # lower 8 mm overlap it with the fingertips 3 mm up (docs/cell.md, flat parts).
    req = _scene_with_a_box([0.045, 0.01, 0.0055], 0.0)
    grasps = propose_analytic(req)
    assert grasps, "a flat bar in the open must be graspable"
    best = grasps[0]
    tip = best.position[2] - req.hand.finger_below_tcp_m
    assert 0.002 < tip < 0.0045
    assert abs(best.rotation[:2, 1] @ [0.0, 1.0]) > np.cos(np.radians(45))  # across the bar, not along it
