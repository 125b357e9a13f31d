"""Re-perception geometry: matching the target in a new view, and how far a refinement moved it."""

import numpy as np
import pytest

from binpick.perception import Grasp
from binpick.perception.grasp import HALF_TURN, top_down_rotation
from binpick.perception.refine import aligned, change, match, opening_angle_deg


def grasp(x, y, z=0.05, yaw_deg=0.0, score=0.5):
    a = np.radians(yaw_deg)
    return Grasp(np.array([x, y, z]), top_down_rotation((np.cos(a), np.sin(a))), 0.04, score)


def test_match_takes_the_nearest_detection_within_the_radius_not_the_best_scored():
    target = grasp(0.50, 0.00)
    near = grasp(0.512, 0.004, score=0.3)
    strong_but_far = grasp(0.56, 0.00, score=0.99)
    other = grasp(0.45, 0.05)
    found = match(target, [strong_but_far, near, other], radius_m=0.03)
    assert found is not None
    np.testing.assert_allclose(found.position, near.position)


def test_match_reports_the_target_gone_when_nothing_is_within_the_radius():
    assert match(grasp(0.5, 0.0), [grasp(0.54, 0.0), grasp(0.5, 0.04)], radius_m=0.03) is None
    assert match(grasp(0.5, 0.0), [], radius_m=0.03) is None


def test_a_detection_turned_further_than_the_limit_is_another_grasp_not_the_target_refined():
    target = grasp(0.50, 0.00, yaw_deg=10)
    turned = grasp(0.501, 0.0, yaw_deg=82)  # nearest, but its opening turns 72 degrees
    near_enough = grasp(0.51, 0.0, yaw_deg=-15)  # further off, turned 25 degrees
    assert match(target, [turned, near_enough], radius_m=0.03, max_turn_deg=30.0).position[0] == pytest.approx(0.51)
    assert match(target, [turned], radius_m=0.03, max_turn_deg=30.0) is None
    assert match(target, [turned], radius_m=0.03) is not None  # no limit: any turn
    assert match(target, [grasp(0.5, 0.0, yaw_deg=190 + 20)], radius_m=0.03, max_turn_deg=30.0) is not None  # a half
    # turn and 20 degrees: the opening has no sign


def test_match_measures_in_3d_so_an_object_below_the_target_does_not_match():
    target = grasp(0.5, 0.0, z=0.09)
    below = grasp(0.5, 0.0, z=0.05)  # same pixel from above, 4 cm deeper: a different object
    assert match(target, [below], radius_m=0.03) is None


def test_a_half_turn_is_the_same_parallel_jaw_grasp_and_aligned_keeps_the_wrist_near():
    g = grasp(0.5, 0.0, yaw_deg=100)
    ref = grasp(0.5, 0.0, yaw_deg=-85)
    out = aligned(g, ref.rotation)
    assert out.rotation[:, 1] @ ref.rotation[:, 1] > 0
    np.testing.assert_allclose(out.rotation, g.rotation @ HALF_TURN)
    np.testing.assert_allclose(out.rotation[:, 2], g.rotation[:, 2])  # same approach
    assert np.linalg.det(out.rotation) == pytest.approx(1.0)
    assert aligned(g, g.rotation) is g


@pytest.mark.parametrize(
    ("yaw_a", "yaw_b", "expected"), [(0, 10, 10), (0, 170, 10), (30, -60, 90), (45, 225, 0), (-20, 20, 40)]
)
def test_opening_angle_has_no_sign(yaw_a, yaw_b, expected):
    a, b = grasp(0, 0, yaw_deg=yaw_a), grasp(0, 0, yaw_deg=yaw_b)
    assert opening_angle_deg(a.rotation[:, 1], b.rotation[:, 1]) == pytest.approx(expected, abs=1e-6)


def test_change_reports_millimetres_and_degrees():
    before = grasp(0.50, 0.00, z=0.05, yaw_deg=0)
    after = grasp(0.503, 0.004, z=0.05, yaw_deg=165)
    mm, deg = change(before, after)
    assert mm == pytest.approx(5.0)
    assert deg == pytest.approx(15.0)


def test_reapproach_keeps_the_opening_direction_and_gives_a_proper_rotation():
    from binpick.perception.refine import reapproach

    tilted = Grasp(np.zeros(3), top_down_rotation((1.0, 0.0)), 0.04, 0.5)
    tilt = 0.2
    c, s = np.cos(tilt), np.sin(tilt)
    tilted.rotation = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ tilted.rotation  # camera tilted by the motion
    out = reapproach(tilted, np.array([0.0, 0.0, -1.0]))
    np.testing.assert_allclose(out.rotation[:, 2], [0, 0, -1], atol=1e-12)
    assert abs(out.rotation[:, 1] @ [0, 0, 1]) < 1e-12  # opening horizontal again
    assert opening_angle_deg(out.rotation[:, 1], tilted.rotation[:, 1]) == pytest.approx(np.degrees(tilt))
    np.testing.assert_allclose(out.rotation.T @ out.rotation, np.eye(3), atol=1e-12)
    assert np.linalg.det(out.rotation) == pytest.approx(1.0)


def _frame_looking_down(surface_z: float, camera_z: float = 0.40):
    from binpick.core.geometry import Frame, Intrinsics

    intr = Intrinsics.symmetric(64, 48, 60.0)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.5, 0.0, camera_z]
    depth = np.full((48, 64), camera_z - surface_z, np.float32)
    return Frame(np.zeros((48, 64, 3), np.uint8), depth, intr, T)


@pytest.mark.parametrize(
    ("surface_z", "there"),
    [(0.05, True), (0.042, True), (0.0, False), (0.12, False)],  # in place, lower lip, gone to the floor, covered
)
def test_the_depth_at_the_target_says_whether_it_is_still_there(surface_z, there):
    from binpick.perception.refine import still_there, surface_offset

    target = grasp(0.52, 0.01, z=0.04)  # 1 cm below its object's top at z = 0.05
    offset = surface_offset(target, _frame_looking_down(surface_z))
    assert offset == pytest.approx(0.04 - surface_z, abs=1e-6)
    assert still_there(offset) is there


def test_a_target_out_of_view_counts_as_there():
    from binpick.perception.refine import still_there, surface_offset

    offset = surface_offset(grasp(0.9, 0.5, z=0.04), _frame_looking_down(0.05))
    assert offset is None and still_there(offset)
