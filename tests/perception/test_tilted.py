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


def _hands():
    from binpick.description.hand import HandGeometry
    from binpick.description.hardware import GripperConfig

    return HandGeometry.of(GripperConfig(fingers="franka")), HandGeometry.of(GripperConfig(fingers="long"))


def test_the_hand_checked_is_the_configured_hand():
    """A ledge 6 cm above the TCP (2 cm above the floor) beside the fingers: the stock palm (3.9 cm up) meets
    it, the palm on 4 cm longer fingers (7.9 cm up) clears it. The tilted check must tell the hands apart."""
    from binpick.perception.grasp import top_down_rotation
    from binpick.perception.heightmap import GRID_M
    from binpick.perception.tilted import CLEAR_M, hand_gap

    stock, long = _hands()
    n = int(0.6 / GRID_M)
    hmap = np.zeros((n, n))
    origin = np.array([-0.3, -0.3, 0.0])
    ys = origin[1] + (np.arange(n) + 0.5) * GRID_M
    hmap[:, np.abs(ys) > 0.05] = 0.08  # the ledge either side of the fingers, along the opening (y)
    R, tcp = top_down_rotation(np.array([0.0, 1.0])), np.array([0.0, 0.0, 0.02])
    gaps = {h.palm_above_tcp_m: hand_gap(hmap, 0.3, origin, tcp, R, 0.03, h) for h in (stock, long)}
    assert gaps[stock.palm_above_tcp_m] < 0 < CLEAR_M < gaps[long.palm_above_tcp_m]


def test_the_tilted_grasps_change_with_the_finger_length():
    from dataclasses import replace

    stock, long = _hands()
    req = tote_view([(0.5, 0.148, [0.02, 0.02, 0.02], 0.0), (0.5, 0.09, [0.03, 0.03, 0.05], 0.0)])
    by_stock = [g.position.round(3).tolist() for g in propose_tilted(replace(req, hand=stock))]
    by_long = [g.position.round(3).tolist() for g in propose_tilted(replace(req, hand=long))]
    assert by_stock and by_long and by_stock != by_long
