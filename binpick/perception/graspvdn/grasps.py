"""GraspVDN's grasps from its map peaks: the vertical grasping strategy (Eq. 11-15) and, with
`width: depth`, the opening and grasp depth read from the depth image along the opening line.

Pure geometry on a depth image and a camera: no network.
"""

from __future__ import annotations

import numpy as np

from binpick.core.geometry import deproject, transform
from binpick.description.hand import FRANKA_HAND, OPEN_MARGINS_M, HandGeometry
from binpick.perception.grasp import Grasp, PerceptionRequest
from binpick.perception.heightmap import FINGERTIP_ABOVE_FLOOR_M

GRASP_DEPTH_M = 0.015  # paper mode: TCP below the surface seen at m'
STEP_M = 0.002
# Measured in 30-object runs: objects held wider than 5 cm slipped in 11 of 29 lifts, narrower ones in 2 of 131.
MAX_HELD_WIDTH_M = 0.05


def surface_depth(depth: np.ndarray, u: float, v: float, r: int = 2) -> float:
    h, w = depth.shape
    i, j = int(round(v)), int(round(u))
    patch = depth[max(i - r, 0) : i + r + 1, max(j - r, 0) : j + r + 1]
    patch = patch[np.isfinite(patch)]
    return float(np.median(patch)) if patch.size else float("nan")


def vertical_grasp(
    req: PerceptionRequest, m_px, u_px, score: float, width_mode="depth", approach_mode="axis"
) -> Grasp | None:
    """Eq. 11-15: the grasp at a map peak m' with opening direction u', in the world frame; None where the
    depth image shows no opening the fingers can reach."""
    f = req.frame
    intr = f.intrinsics
    z_s = surface_depth(f.depth_m, *m_px)
    if not np.isfinite(z_s) or not (0 <= m_px[0] < intr.width and 0 <= m_px[1] < intr.height):
        return None
    width, depth = req.max_width_m, GRASP_DEPTH_M
    if width_mode == "depth":
        refined = depth_profile(f.depth_m, m_px, u_px, z_s, intr.fx, req.max_width_m, req.hand)
        if refined is None or not refined[2]:
            return None  # the depth image shows no opening the fingers can reach here
        width, depth, _, shift_m = refined
        m_px = m_px + shift_m * intr.fx / z_s * u_px  # centre the hand on the object's extent
    z = z_s + depth
    m = deproject(m_px[0], m_px[1], z, intr)  # Eq. 11-13
    p = deproject(m_px[0] + 10 * u_px[0], m_px[1] + 10 * u_px[1], z, intr)
    approach = m / np.linalg.norm(m) if approach_mode == "ray" else np.array([0.0, 0.0, 1.0])
    y = p - m
    y -= approach * (y @ approach)
    y /= np.linalg.norm(y)
    R_cam = np.stack([np.cross(y, approach), y, approach], axis=1)  # Eq. 15, columns in our grasp order
    position = transform(f.cam_to_world, m)
    if np.any(position[:2] < req.roi_min[:2]) or np.any(position[:2] > req.roi_max[:2]):
        return None
    position[2] = max(position[2], req.roi_min[2] + req.hand.finger_below_tcp_m + FINGERTIP_ABOVE_FLOOR_M)
    R = f.cam_to_world[:3, :3] @ R_cam
    return Grasp(position, R, float(width), float(score), (float(m_px[0]), float(m_px[1])))


def depth_profile(depth, m_px, u_px, z_s: float, fx: float, max_w: float, hand: HandGeometry = FRANKA_HAND):
    """From the depth image around a peak: the grasp depth the palm allows, the object's extent along
    the opening line at that depth, and the narrowest opening whose fingers land in free space.
    Returns (opening, grasp depth, fingers free, shift of the centre along u) or None."""
    px_per_m = fx / z_s
    perp = np.array([-u_px[1], u_px[0]])

    def sample(t, s):
        pts = m_px + t[..., None] * px_per_m * u_px + s[..., None] * px_per_m * perp
        uu = np.clip(np.round(pts[..., 0]).astype(int), 0, depth.shape[1] - 1)
        vv = np.clip(np.round(pts[..., 1]).astype(int), 0, depth.shape[0] - 1)
        return depth[vv, uu]

    t = np.arange(-max_w / 2 - hand.finger_thick_m - 0.005, max_w / 2 + hand.finger_thick_m + 0.005 + 1e-9, STEP_M)
    line = sample(t, np.zeros_like(t))
    mid = len(t) // 2
    across, along = hand.palm_size_m
    pt, ps = np.meshgrid(np.linspace(-along / 2, along / 2, 21), np.linspace(-across / 2, across / 2, 3))
    palm_top = float(np.min(sample(pt, ps)))  # nearest surface under the palm
    fs = np.linspace(-hand.finger_width_m / 2, hand.finger_width_m / 2, 3)
    for want in hand.grasp_depths_m:  # deep first, as the labels were made
        z_grasp = min(z_s + want, palm_top + hand.palm_above_tcp_m - 0.002)  # as deep as the palm allows
        if z_grasp - z_s < hand.min_depth_m:
            return None
        solid = line < z_grasp
        if not solid[mid]:
            return None  # the peak is not on material at the grasp height
        right = np.argmax(~solid[mid:]) if (~solid[mid:]).any() else len(t) - mid
        left = np.argmax(~solid[mid::-1]) if (~solid[mid::-1]).any() else mid + 1
        width = (right + left - 1) * STEP_M
        if width + OPEN_MARGINS_M[0] > max_w or width > MAX_HELD_WIDTH_M:
            return None
        shift = (right - left) * STEP_M / 2
        tip = z_grasp + hand.finger_below_tcp_m
        for margin in OPEN_MARGINS_M:
            o = min(width + margin, max_w) / 2
            ft = np.linspace(o, o + hand.finger_thick_m, 4)
            zt, zs = np.meshgrid(np.concatenate([shift + ft, shift - ft]), fs)
            if np.min(sample(zt, zs)) > tip:  # free space below the fingertips on both sides
                return min(width + margin, max_w), z_grasp - z_s, True, shift
    return max_w, z_grasp - z_s, False, shift
