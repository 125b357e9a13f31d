"""GraspVDN's 6-DOF conversion (Eq. 11-15) and the depth-profile width, on synthetic depth images."""

import numpy as np
import pytest

from binpick.core.geometry import Frame, Intrinsics, deproject, project, transform
from binpick.perception.grasp import PerceptionRequest
from binpick.perception.graspvdn.grasps import depth_profile, vertical_grasp

INTR = Intrinsics.symmetric(320, 240, 300.0)


def _scene(box_w=0.04, box_l=0.06, height=0.05, floor=0.75, centre=(160.0, 120.0)):
    """Depth of a flat floor with a box on it, seen straight down; the box is box_w wide along x."""
    depth = np.full((240, 320), floor, np.float32)
    top = floor - height
    px = INTR.fx / top
    u0, v0 = centre
    rows = slice(int(v0 - box_l / 2 * px), int(v0 + box_l / 2 * px))
    depth[rows, int(u0 - box_w / 2 * px) : int(u0 + box_w / 2 * px)] = top
    return depth


def _request(depth):
    cam = np.eye(4)
    cam[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
    cam[:3, 3] = [0, 0, 0.75]
    frame = Frame(np.zeros((240, 320, 3), np.uint8), depth, INTR, cam)
    return PerceptionRequest(frame, np.array([-0.3, -0.3, 0.0]), np.array([0.3, 0.3, 0.3]), 0.08)


def test_depth_profile_measures_the_object_and_frees_the_fingers():
    depth = _scene()
    out = depth_profile(depth, np.array([160.0, 120.0]), np.array([1.0, 0.0]), 0.70, INTR.fx, 0.08)
    opening, grasp_depth, free, shift = out
    assert free
    assert grasp_depth == pytest.approx(0.02)
    assert opening == pytest.approx(0.04 + 0.016, abs=0.005)
    assert abs(shift) < 0.005  # the drawn box is centred to within a pixel (2.3 mm)


@pytest.mark.parametrize("box_w", [0.09, 0.06])
def test_grasps_too_wide_for_the_stroke_or_to_hold_are_dropped(box_w):
    """9 cm does not fit the 8 cm stroke; 6 cm fits, but objects held wider than 5 cm slipped in the cell."""
    depth = _scene(box_w=box_w, box_l=0.03)
    assert depth_profile(depth, np.array([160.0, 120.0]), np.array([1.0, 0.0]), 0.70, INTR.fx, 0.08) is None
    assert vertical_grasp(_request(depth), np.array([160.0, 120.0]), np.array([1.0, 0.0]), 1.0) is None
    across = vertical_grasp(_request(depth), np.array([160.0, 120.0]), np.array([0.0, 1.0]), 1.0)
    assert across is not None and across.width_m == pytest.approx(0.03 + 0.016, abs=0.005)


@pytest.mark.parametrize("approach", ["axis", "ray"])
def test_vertical_grasp_frame(approach):
    """Eq. 11-15: the grasp sits at the deprojected peak, opens along the image direction, and is a rotation."""
    depth = _scene(centre=(200.0, 100.0))
    u = np.array([np.cos(0.3), np.sin(0.3)])
    g = vertical_grasp(_request(depth), np.array([200.0, 100.0]), u, 0.9, "paper", approach)
    R = g.rotation
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) == pytest.approx(1.0)
    m_cam = deproject(200.0, 100.0, 0.70 + 0.015, INTR)
    assert np.allclose(g.position, [m_cam[0], -m_cam[1], 0.75 - m_cam[2]], atol=1e-6)
    assert g.width_m == pytest.approx(0.08)  # the paper's width: w at half the maximum opening
    cam_from_world = np.linalg.inv(_request(depth).frame.cam_to_world)
    a, b = (project(transform(cam_from_world, x), INTR) for x in (g.position, g.position + 0.01 * R[:, 1]))
    seen = (b - a) / np.linalg.norm(b - a)
    assert abs(abs(seen @ u) - 1) < 1e-9  # the opening projects onto the image direction u' (Eq. 15)
    if approach == "axis":
        assert np.allclose(R[:, 2], [0, 0, -1])
    else:
        ray = np.array([m_cam[0], -m_cam[1], -m_cam[2]])
        assert np.allclose(R[:, 2], ray / np.linalg.norm(ray))


def test_the_cells_peak_threshold_is_its_config_not_the_checkpoints():
    from pydantic import ValidationError

    from binpick.perception.factory import build_proposer
    from binpick.perception.graspvdn.config import GraspVDNConfig

    assert build_proposer(GraspVDNConfig()).threshold == 0.3
    assert build_proposer(GraspVDNConfig(peak_threshold=0.2)).threshold == 0.2
    with pytest.raises(ValidationError, match="peak_threshold"):
        GraspVDNConfig(peak_threshold=1.5)


def test_crossed_grasps_are_each_peak_turned_a_quarter_and_scored_down():
    """perception.cross: a 9 x 3 cm box whose peak points along its long side (too wide to hold) still gets
    the grasp across it, at 0.3 of the peak's value."""
    from types import SimpleNamespace

    from binpick.perception.graspvdn.decode import Peak
    from binpick.perception.graspvdn.proposer import CROSS_SCORE, GraspVDNProposer

    req = _request(_scene(box_w=0.09, box_l=0.03))
    found = [Peak(0.0, 0.0, 0.8, 1.0, 0.0)]
    own = SimpleNamespace(width_mode="depth", approach="axis")
    assert vertical_grasp(req, np.array([160.0, 120.0]), np.array([1.0, 0.0]), 0.8) is None
    at, along = [np.array([160.0, 120.0])], [np.array([1.0, 0.0])]
    assert GraspVDNProposer.grasps_at(own, req, found, at, along, 5) == []
    (crossed,) = GraspVDNProposer.grasps_at(own, req, found, at, along, 5, turned=True)
    assert crossed.score == pytest.approx(0.8 * CROSS_SCORE)
    assert crossed.width_m == pytest.approx(0.03 + 0.016, abs=0.005)
    assert GraspVDNProposer.grasps_at(own, req, found, at, along, 0, turned=True) == []


def test_a_depth_image_full_of_holes_gives_a_height_map_and_no_numpy_warning():
    import warnings

    from binpick.perception.heightmap import height_map

    depth = _scene()
    depth[::2] = np.nan  # the heavy-hole sensor settings of issue 46 (dark_below 0.5, no hole filling)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "invalid value encountered in cast" reached stderr before
        hmap, seen, _ = height_map(_request(depth))
    assert seen.any() and np.isfinite(hmap[seen]).all()
    full = height_map(_request(_scene()))[0]
    assert abs(hmap.max() - full.max()) < 1e-3  # the box's top is still seen through the holes
