"""Re-perception geometry: find the target grasp again in a closer view and say how far it moved.

Pure geometry on Grasp objects, in the world frame: no simulator, no network.
"""

from __future__ import annotations

import numpy as np

from binpick.core.geometry import Frame, project, transform
from binpick.perception.grasp import HALF_TURN, Grasp, turn_nearer


def opening_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two opening directions, which have no sign: in [0, 90] degrees."""
    c = abs(float(a @ b)) / max(float(np.linalg.norm(a) * np.linalg.norm(b)), 1e-12)
    return float(np.degrees(np.arccos(np.clip(c, 0.0, 1.0))))


def aligned(grasp: Grasp, reference: np.ndarray) -> Grasp:
    """The same grasp turned by half a turn where that keeps the wrist closer to `reference`'s rotation."""
    if not turn_nearer(grasp.rotation, reference):
        return grasp
    return Grasp(grasp.position, grasp.rotation @ HALF_TURN, grasp.width_m, grasp.score, grasp.pixel, dict(grasp.info))


def match(target: Grasp, candidates: list[Grasp], radius_m: float, max_turn_deg: float = 90.0) -> Grasp | None:
    """The candidate nearest the target's grasp point in 3D, within `radius_m`, whose opening turns at most
    `max_turn_deg` from the target's; None when the target is gone or seen only as another grasp.

    Distance, not score, picks the match: a closer view ranks the pile afresh, and the target is the object
    the arm is already moving to.
    """
    best, best_d = None, radius_m
    for g in candidates:
        d = float(np.linalg.norm(g.position - target.position))
        if d <= best_d and opening_angle_deg(g.rotation[:, 1], target.rotation[:, 1]) <= max_turn_deg:
            best, best_d = g, d
    return None if best is None else aligned(best, target.rotation)


def change(before: Grasp, after: Grasp) -> tuple[float, float]:
    """How far a refinement moved the grasp: (mm, degrees of the opening direction)."""
    mm = 1000.0 * float(np.linalg.norm(after.position - before.position))
    return mm, opening_angle_deg(before.rotation[:, 1], after.rotation[:, 1])


def reapproach(grasp: Grasp, approach: np.ndarray) -> Grasp:
    """The grasp with another approach axis, its opening direction kept as near as the new axis allows.

    A look on the move sees the pile through a camera tilted by the arm's motion, and GraspVDN approaches
    along the optical axis; the first look's approach (top-down) is the one the labels were made for.
    """
    z = approach / np.linalg.norm(approach)
    y = grasp.rotation[:, 1] - z * (grasp.rotation[:, 1] @ z)
    y /= np.linalg.norm(y)
    R = np.stack([np.cross(y, z), y, z], axis=1)
    return Grasp(grasp.position, R, grasp.width_m, grasp.score, grasp.pixel, dict(grasp.info))


def surface_offset(target: Grasp, frame: Frame, patch_px: int = 2) -> float | None:
    """Observed depth at the target's pixel minus the target's own depth, in the new frame's optical
    frame: about 0 to -2 cm while the object is still there (its top lies above the grasp point), positive
    when the camera now sees past where it was, strongly negative when something lies on it. None when the
    target is out of view."""
    p = transform(np.linalg.inv(frame.cam_to_world), target.position)
    if p[2] <= 0:
        return None
    u, v = np.round(project(p, frame.intrinsics)).astype(int)
    h, w = frame.depth_m.shape
    if not (0 <= u < w and 0 <= v < h):
        return None
    patch = frame.depth_m[max(v - patch_px, 0) : v + patch_px + 1, max(u - patch_px, 0) : u + patch_px + 1]
    return float(np.median(patch)) - float(p[2])


def still_there(offset: float | None, below_m: float = 0.01, above_m: float = 0.04) -> bool:
    """Whether a surface offset says the target is where it was (unknown counts as there)."""
    return offset is None or -above_m <= offset <= below_m
